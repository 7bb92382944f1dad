"""radios stands alone: importing it (all of it) pulls in neither cosim nor zenoh."""

from __future__ import annotations

import json
import subprocess
import sys

CODE = """
import json, sys
import radios
import radios.channel, radios.rng, radios._kernels, radios.delay, radios.loss
import radios.radio, radios.estimators, radios.observer
import radios.airtime, radios.mac, radios.shadowing, radios._mac_kernel
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("cosim", "zenoh"))
print(json.dumps({"bad": bad, "radios": "radios" in sys.modules}))
"""


def test_radios_imports_neither_cosim_nor_zenoh(tmp_path: object) -> None:
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         cwd=str(tmp_path), timeout=120, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["radios"] is True
    assert result["bad"] == []
