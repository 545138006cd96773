"""Linear models shared by several test files (importable: pytest puts tests/ on sys.path)."""

from pathlib import Path

from uav_fdi.linear.linearize import load_linear_model

TRIM_DIR = Path(__file__).resolve().parents[1] / "trim"


def committed_model(backend="builtin", airspeed_mps=25):
    """The committed trim/ linear model of our aircraft (A, B)."""
    lm = load_linear_model(TRIM_DIR / f"{backend}_{airspeed_mps}mps_100m.json")
    return lm.A, lm.B
