"""`make bench`: every benchmark in turn (cohort simulation, bound, training, real time,
dataset reading, pool workers and their threads, resume)."""

import subprocess
import sys
from pathlib import Path

here = Path(__file__).parent
for script in ("bench_bound.py", "bench_realtime.py", "bench_train.py", "bench_cohort.py",
               "bench_io.py", "bench_workers.py", "bench_pool_threads.py", "bench_resume.py"):
    print(f"== {script}", flush=True)
    subprocess.run([sys.executable, str(here / script)], check=True)
