"""LSL on loopback only: liblsl reads LSLAPICFG at its first call, before any test runs."""

import os
import tempfile
from pathlib import Path

from emgdz.live.lsl import LOOPBACK_CFG

if "LSLAPICFG" not in os.environ:
    _CFG = Path(tempfile.mkdtemp(prefix="emgdz-lsl-")) / "lsl_api.cfg"
    _CFG.write_text(LOOPBACK_CFG)
    os.environ["LSLAPICFG"] = str(_CFG)
