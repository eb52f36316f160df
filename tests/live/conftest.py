"""LSL on loopback only: liblsl reads LSLAPICFG at its first call, before any test runs."""

import os
from pathlib import Path

from emgdz.live.lsl import LOOPBACK_CFG

_CFG = Path(__file__).with_name(".lsl_api_loopback.cfg")
if "LSLAPICFG" not in os.environ:
    if not _CFG.is_file() or _CFG.read_text() != LOOPBACK_CFG:
        _CFG.write_text(LOOPBACK_CFG)
    os.environ["LSLAPICFG"] = str(_CFG)
