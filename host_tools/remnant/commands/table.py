"""``remnant table``: build (and inspect) the firmware's Everett table blob from sim weights."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from remnant.argtypes import finite, float_in, input_file, output_file
from remnant.cli import CliError, CliFailure
from remnant.commands._types import LEVELS_MAX, a_max_volts, levels, weights_source
from remnant.wire import A_MAX_LIMIT_V

NAME = "table"
HELP = "build or inspect the firmware's Everett table blob (table.bin) from Preisach weights"

GAUSSIAN_DEFAULT = {"mu": 100.0, "s_w": 80.0, "s_c": 150.0}


def add_arguments(p):
    sub = p.add_subparsers(dest="table_cmd", required=True, metavar="ACTION")
    b = sub.add_parser("build", help="write a table blob", description="write a table blob from weights")
    b.add_argument("--weights", type=weights_source, default="uniform",
                   help="uniform | gaussian | PATH (.npy or CSV, n x n, W[i, j] alpha index i) [uniform]")
    b.add_argument("--a-max", type=a_max_volts, default=400.0,
                   help=f"A_max in volts, 1..{A_MAX_LIMIT_V} [400]")
    b.add_argument("--n", type=levels, default=1000,
                   help=f"relays per axis for uniform/gaussian, 2..{LEVELS_MAX} [1000]")
    b.add_argument("--thresholds", choices=("centres", "nodes"), default="centres",
                   help="threshold placement of the weights [centres]")
    b.add_argument("--gain", type=float_in(0.0, lo_open=True), default=None, help="table gain [the weights' total mass]")
    b.add_argument("--offset", type=finite, default=0.0, help="table offset, normalized units [0]")
    b.add_argument("-o", "--output", type=output_file, required=True, help="output file (table.bin)")
    i = sub.add_parser("info", help="validate a blob and print its header", description="validate and describe a blob")
    i.add_argument("blob", type=input_file, help="table.bin")


def _weights(args) -> np.ndarray:
    kind = args.weights
    if kind in ("uniform", "gaussian"):
        try:
            from remnant import _sim
        except ImportError as exc:  # the extension is built by scripts/setup
            raise CliError(f"--weights {kind} needs the sim extension remnant._sim ({exc})") from exc
        if kind == "uniform":
            return np.asarray(_sim.weights_uniform(args.n))
        g = GAUSSIAN_DEFAULT
        return np.asarray(_sim.weights_gaussian(args.n, args.a_max, g["mu"], g["s_w"], g["s_c"], args.thresholds))
    try:
        from remnant.weights import load_weights
    except ImportError:
        load_weights = None
    try:
        if load_weights is not None:
            return load_weights(kind)
        path = Path(kind)
        return np.load(path) if path.suffix == ".npy" else np.loadtxt(path, delimiter=",", ndmin=2)
    except OSError as exc:
        raise CliFailure(f"{kind}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise CliError(str(exc)) from None


def run(args):
    from remnant import table_blob as tb

    if args.table_cmd == "build":
        W = _weights(args)
        try:
            blob = tb.write_blob(args.output, W, args.a_max, gain=args.gain, offset=args.offset,
                                 placement=args.thresholds)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        except OSError as exc:
            raise CliFailure(f"cannot write {args.output}: {exc.strerror or exc}") from None
        t = tb.read_blob(blob)
        print(f"{args.output}: {len(blob)} bytes, {t.levels} levels, A_max {t.a_max:g} V, gain {t.gain:.6g}, "
              f"offset {t.offset:g}, from {W.shape[0]}x{W.shape[0]} weights ({args.weights})")
        return 0
    try:
        t = tb.read_blob(Path(args.blob).read_bytes())
    except OSError as exc:
        raise CliFailure(f"{args.blob}: {exc.strerror or exc}") from None
    except tb.TableBlobError as exc:
        print(f"{args.blob}: INVALID ({exc})")
        return 1
    print(f"{args.blob}: valid, {t.levels} levels, A_max {t.a_max:g} V, gain {t.gain:.6g}, offset {t.offset:g}, "
          f"total mass {t.F[-1, 0] / (1 << tb.EV_FRAC_BITS):.9g}")
    return 0
