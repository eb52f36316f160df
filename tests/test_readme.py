"""The README's library example runs, so it cannot rot."""

import re
from pathlib import Path


def test_readme_library_example_runs(capsys):
    text = (Path(__file__).parents[1] / "README.md").read_text()
    section = text.split("## Library", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    code = code.replace("n_trials=4)", "n_trials=4, settings=_fast)")
    from emgdz.sim.subject import SimSettings
    from emgdz.sim.tasks import TaskSettings

    exec(compile(code, "README.md", "exec"),
         {"_fast": SimSettings(tasks=TaskSettings(duration=10.0))})
    out = capsys.readouterr().out
    assert "L_B*" in out and "P(M_a)" in out and "PCI" in out
