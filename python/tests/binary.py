"""What the test modules share: the `limen` binary (LIMEN_BIN; CI: the one `cargo test`
built), stylus paths as its CSV input, and a check that `limen.simulate`'s columns are
the binary's."""

import os
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("LIMEN_BIN", str(ROOT / "target" / "debug" / "limen"))


def run(*args):
    """Run the binary; its standard output (it must succeed)."""
    out = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


def run_fails(*args):
    """Run the binary; its standard error (it must fail)."""
    out = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    assert out.returncode != 0
    return out.stderr


def write_path_csv(path, hips):
    """An `N x 3` stylus path as `limen simulate --input`'s CSV, one row a millisecond."""
    rows = (f"{k * 1e-3!r},{x!r},{y!r},{z!r}\n" for k, (x, y, z) in enumerate(np.asarray(hips).tolist()))
    path.write_text("t,x,y,z\n" + "".join(rows))


def assert_columns_match(ours, csv_path):
    """`limen.simulate`'s dict has the columns of the binary's tick log, in order, with
    the same values (words equal, numbers within the log's rounding)."""
    header, *rows = Path(csv_path).read_text().splitlines()
    columns = header.split(",")
    assert list(ours) == columns
    cells = [r.split(",") for r in rows]
    for k, name in enumerate(columns):
        theirs = [c[k] for c in cells]
        if isinstance(ours[name], list):
            assert ours[name] == theirs, name
        else:
            assert np.allclose(ours[name], np.array(theirs, dtype=float), rtol=0, atol=1e-9), name
