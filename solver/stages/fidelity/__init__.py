"""Stage ``fidelity``: the plan flown in closed loop -- noisy GPS and accelerometer, wind,
actuator lag, an EKF per drone and an MPC tracking its reference -- over many Monte Carlo runs.

Modules: :mod:`.config` (settings), :mod:`.estimator` (EKF), :mod:`.controller` (MPC and the PD
baseline), :mod:`.simulate` (plant, sensors and one run), :mod:`.montecarlo` (runs and metrics).
"""

from .config import FidelityConfig
from .montecarlo import TIMING_KEYS, FidelityResult, check_fidelity

__all__ = ["FidelityConfig", "FidelityResult", "TIMING_KEYS", "check_fidelity"]
