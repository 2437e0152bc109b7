"""The smoothing options shared by ``track`` and ``export``: ``--filter`` and its parameters in
user units (Hz, frames, mm, degrees), and ``--lag`` for the tracker's own fixed-lag smoother."""

from __future__ import annotations

import argparse

from .common import non_negative_int, positive_float, positive_int

#: option dest -> (filter it belongs to, config field)
_PARAMS = {
    "cutoff": ("butterworth", "cutoff_hz"),
    "order": ("butterworth", "order"),
    "window": ("savgol", "window"),
    "polyorder": ("savgol", "polyorder"),
    "kalman_model": ("kalman", "model"),
    "process_noise_mm": ("kalman", "process_noise_mm"),
    "process_noise_deg": ("kalman", "process_noise_deg"),
    "measurement_noise_mm": ("kalman", "measurement_noise_mm"),
    "measurement_noise_deg": ("kalman", "measurement_noise_deg"),
}


def parse_lag(text: str) -> int | None:
    """``off`` or a whole number of frames >= 0."""
    if text.strip().lower() in ("off", "none"):
        return None
    return non_negative_int(text)


def add_filter_arguments(p: argparse.ArgumentParser) -> None:
    """``--filter`` and its parameters."""
    from ..smoothing import FILTERS

    g = p.add_argument_group("post-hoc filter of the pose track (joint angles and position; bone lengths stay exact)")
    g.add_argument("--filter", choices=FILTERS, default="none",
                   help="butterworth (zero-phase low-pass), kalman (Rauch-Tung-Striebel smoother), "
                        "savgol (Savitzky-Golay); default none")
    g.add_argument("--cutoff", type=positive_float, metavar="HZ", help="butterworth: cut-off in Hz (default 6)")
    g.add_argument("--order", type=positive_int, metavar="N", help="butterworth: order, run forwards and backwards (default 2)")
    g.add_argument("--window", type=positive_int, metavar="FRAMES", help="savgol: window in frames, odd (default 15)")
    g.add_argument("--polyorder", type=non_negative_int, metavar="N", help="savgol: polynomial degree (default 2)")
    g.add_argument("--kalman-model", choices=("velocity", "acceleration"), help="kalman: constant velocity (default) or acceleration")
    g.add_argument("--process-noise-mm", type=positive_float, metavar="MM",
                   help="kalman: white acceleration of the position, mm/s^2 (default 20000; jerk, mm/s^3, for the acceleration model)")
    g.add_argument("--process-noise-deg", type=positive_float, metavar="DEG",
                   help="kalman: white acceleration of the angles, deg/s^2 (default 2000; jerk, deg/s^3, for the acceleration model)")
    g.add_argument("--measurement-noise-mm", type=positive_float, metavar="MM", help="kalman: position noise, mm (default 10)")
    g.add_argument("--measurement-noise-deg", type=positive_float, metavar="DEG", help="kalman: angle noise, degrees (default 3)")


def add_lag_argument(p: argparse.ArgumentParser, default: int | None) -> None:
    p.add_argument("--lag", type=parse_lag, default=default, metavar="FRAMES|off",
                   help=f"the tracker's fixed-lag smoother: frames of delay (0 = causal, off = raw estimates; "
                        f"default {default if default is not None else 'off'})")


def filter_from_args(args):
    """The filter config ``--filter`` and its parameters ask for; a parameter given for
    another filter is an error (``--window`` with ``--filter butterworth``)."""
    from ..errors import InputDataError
    from ..smoothing import filter_config

    name = args.filter
    params = {}
    for dest, (owner, field) in _PARAMS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        if owner != name:
            flag = "--" + dest.replace("_", "-")
            raise InputDataError(f"{flag} applies to --filter {owner}, not --filter {name}")
        params[field] = value
    return filter_config(name, **params)


__all__ = ["add_filter_arguments", "add_lag_argument", "filter_from_args", "parse_lag"]
