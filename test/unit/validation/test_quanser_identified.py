"""config/quanser-identified.yaml is what its documented `tlfm identify` command gives.

The full re-run takes minutes (docs/validation.md: the wall time and load), so it runs only with
TLFM_SLOW=1 (marked slow); the default check is cheap: the shipped file loads, its header's
final cost is what the re-simulation of the shipped run gives for its values (to the spread
across CPUs, PLATFORM_SPREAD; bit for bit on the fitting machine), and the fit is better than the nominal profile by the recorded margin.
"""
import os
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml

from tlfm_ros import cli
from tlfm_ros.core import params
from tlfm_ros.validation.identify import residuals
from tlfm_ros.validation.recorded import load_results

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = ROOT / "config" / "quanser-identified.yaml"


def _header():
    text = SHIPPED.read_text()
    command = re.search(r"^# Command: (.+)$", text, re.M).group(1)
    start, final = map(float, re.search(r"NRMSE\^2\): (\S+) -> (\S+)$", text, re.M).groups())
    return command, start, final


def _cost(p):
    r = residuals(p, load_results(ROOT / "data" / "quanser-2dsfl", "fsf"))
    return 0.5 * float(r @ r)


#: relative spread of the re-simulated cost across CPUs: the drives' Coulomb friction
#: (stick-slip) turns last-bit differences of the BLAS kernels OpenBLAS picks for the CPU
#: into 0.16 % of the cost. Measured for the shipped values: 0.00718343 (the header, written
#: on the fitting machine), 0.00719448 (an AMD EPYC, OpenBLAS's Zen/Haswell kernels),
#: 0.00718304 (the same machine with OPENBLAS_CORETYPE=Sandybridge). The nominal profile
#: costs 0.0213: a wrong data file, model or profile is far outside this band.
PLATFORM_SPREAD = 5e-3


def test_the_shipped_fit_reproduces_its_cost():
    _, start, final = _header()
    fitted = params.load("quanser-identified")
    assert _cost(fitted) == pytest.approx(final, rel=PLATFORM_SPREAD)
    assert final < 0.5 * start


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("TLFM_SLOW") != "1", reason="minutes: set TLFM_SLOW=1")
def test_rerunning_the_documented_command_reproduces_the_file(tmp_path, monkeypatch):
    command, _, _ = _header()
    argv = shlex.split(command)[1:]
    out = argv.index("--out")
    argv[out + 1] = str(tmp_path / "id")
    monkeypatch.chdir(ROOT)
    assert cli.main(argv) == 0
    new = yaml.safe_load((tmp_path / "id" / "identified.yaml").read_text())
    shipped = yaml.safe_load(SHIPPED.read_text())
    flat_new, flat_old = params.flatten(new), params.flatten(shipped)
    assert flat_new.keys() == flat_old.keys()
    for k, v in flat_old.items():
        if isinstance(v, str) or isinstance(v, bool):
            assert flat_new[k] == v, k
        else:
            np.testing.assert_allclose(flat_new[k], v, rtol=1e-9, err_msg=k)
