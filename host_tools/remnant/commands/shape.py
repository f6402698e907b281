"""``remnant shape``: targets of every channel of a node from a shape over the actuator layout.

    remnant shape --node 0 --zernike 2,0 --amplitude 0.1 --offset 0.1
    remnant shape --node 0 --flat 0.1
    remnant shape --node 0 --file map.npy            (rows x cols values, channel order)

The layout is a rows x cols grid (channel = row * cols + col); by default the most square grid of
the node's channel count (from its Heartbeat, or --channels-count): 256 -> 16 x 16.
"""
from remnant.argtypes import finite, input_file
from remnant.cli import CliError, CliFailure
from remnant.commands._operator import add_bus_args, connect
from remnant.commands._types import channels_count, target, zernike_mode

NAME = "shape"
HELP = "set every channel's target from a Zernike mode, a flat value or a map file"


def add_arguments(p):
    add_bus_args(p)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--zernike", type=zernike_mode, metavar="N,M", help="Zernike mode (n, m), e.g. 2,0 (defocus)")
    g.add_argument("--flat", type=target, metavar="VALUE", help="the same target everywhere")
    g.add_argument("--file", type=input_file, help="map file (.npy or text) with one target per channel")
    p.add_argument("--amplitude", type=finite, default=0.1, help="Zernike amplitude (default 0.1)")
    p.add_argument("--offset", type=finite, default=0.0, help="added to the shape (default 0)")
    p.add_argument("--outside", choices=("offset", "extend"), default="offset",
                   help="channels outside the unit disk: offset only, or the mode continued")
    p.add_argument("--channels-count", type=channels_count, help="channels of the node (default: its heartbeat)")
    p.add_argument("--rows", type=channels_count, help="layout rows (default: most square grid)")
    p.add_argument("--start", action="store_true", help="send START afterwards")


def targets_for(args, channels: int):
    """The targets (channel order) and the layout; CliError when the shape does not fit."""
    from remnant import shapes
    from remnant.can.client import TARGET_MAX, TARGET_MIN

    if args.rows:
        if channels % args.rows:
            raise CliError(f"{channels} channels do not fill {args.rows} rows")
        rows, cols = args.rows, channels // args.rows
    else:
        rows, cols = shapes.grid_shape(channels)
    try:
        if args.zernike:
            n, m = args.zernike
            t = shapes.zernike_map(n, m, rows, cols, amplitude=args.amplitude, offset=args.offset,
                                   outside=args.outside)
        elif args.flat is not None:
            t = shapes.flat_map(channels, args.flat + args.offset)
        else:
            t = shapes.file_map(args.file, channels) + args.offset
    except OSError as exc:
        raise CliFailure(f"{args.file}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if t.min() < TARGET_MIN or t.max() > TARGET_MAX:
        raise CliError(f"shape leaves [-2, 2): min {t.min():g}, max {t.max():g}")
    return t, (rows, cols)


def run(args):
    # with --channels-count the shape is checked before the bus is opened
    shape = targets_for(args, args.channels_count) if args.channels_count else None
    with connect(args) as c:
        channels = args.channels_count
        if shape is None:
            channels = int(c.heartbeat(args.node, timeout=max(1.0, args.timeout))["Channels"])
            shape = targets_for(args, channels)
        t, (rows, cols) = shape
        c.set_targets(args.node, list(enumerate(float(v) for v in t)))
        print(f"node {args.node}: {channels} targets ({rows}x{cols}), "
              f"min {t.min():+.4f} max {t.max():+.4f}")
        if args.start:
            ack = c.command(args.node, "START")
            print(f"node {args.node}: START accepted ({ack.detail} channels)")
    return 0
