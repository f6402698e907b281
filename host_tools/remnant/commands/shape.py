"""``remnant shape``: targets of a node, or of a whole mirror across nodes, from a shape over the
actuator layout; save a mirror's shape to a file and load it back.

    remnant shape --node 0 --zernike 4 --amplitude 0.1 --offset 0.1   Noll 4 (defocus) on node 0
    remnant shape --node 0 --zernike 2,0                              the same mode as (n, m)
    remnant shape --layout mirror.csv --zernike 4 --start             every node of the layout
    remnant shape --node 0 --flat 0.1
    remnant shape --node 0 --file map.npy            (rows x cols values, channel order)
    remnant shape layout mirror.csv --nodes 0,1,2,3  write the demo's layout (16 x 16 per node)
    remnant shape save shape.csv [--layout mirror.csv]   node, channel, x, y, target, achieved,
    remnant shape load shape.json [--start]              state per channel (.csv or .json)

Without --layout the node's actuators are a rows x cols grid (channel = row * cols + col; the
most square grid of its channel count, from its Heartbeat or --channels-count: 256 -> 16 x 16).
A layout file (docs/operator.md) maps (node, channel) -> (x, y) for the whole mirror; the
Zernike pupil is the disk inscribed in the layout and each node gets its part. Remnants
(targets, offset, amplitude) are in normalized full scale [FS].
"""
from remnant.argtypes import finite, input_file, output_file
from remnant.cli import CliError, CliFailure
from remnant.commands._operator import add_bus_args, channel_view, connect, hold_target_note, start_channels
from remnant.commands._types import channels_count, node_list, target, zernike_mode

NAME = "shape"
HELP = "set targets from a Zernike mode, a flat value or a map, across nodes by a layout; save/load shapes"
EPILOG = __doc__.split("\n\n", 1)[1]
ACTIONS = ("set", "save", "load", "layout")


def add_arguments(p):
    p.add_argument("action", nargs="?", choices=ACTIONS, default="set",
                   help="set (default): targets from a shape; save FILE / load FILE: a shape file "
                        "(.csv or .json); layout FILE: write the grid layout of --nodes")
    p.add_argument("path", nargs="?", metavar="FILE", help="the file of save, load and layout")
    add_bus_args(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--zernike", type=zernike_mode, metavar="J|N,M",
                   help="Zernike mode: Noll index J (4 = defocus) or (n, m) as N,M (2,0 = defocus)")
    g.add_argument("--flat", type=target, metavar="VALUE", help="the same target everywhere [FS]")
    g.add_argument("--file", type=input_file, help="map file (.npy or text) with one target per "
                   "channel (per actuator of --layout, in its order) [FS]")
    p.add_argument("--layout", type=input_file, metavar="FILE",
                   help="layout file node,channel,x,y: the shape over every node in it "
                        "(--node is then not used)")
    p.add_argument("--amplitude", type=finite, default=0.1, help="Zernike amplitude [FS] (default 0.1)")
    p.add_argument("--offset", type=finite, default=0.0, help="added to the shape [FS] (default 0)")
    p.add_argument("--outside", choices=("offset", "extend"), default="offset",
                   help="actuators outside the unit disk: offset only, or the mode continued")
    p.add_argument("--channels-count", type=channels_count, help="channels of the node (default: its heartbeat)")
    p.add_argument("--rows", type=channels_count, help="grid rows (default: most square grid)")
    p.add_argument("--nodes", type=node_list, default=[0],
                   help="layout: the nodes of the grid layout, e.g. 0,1,2,3 (default 0)")
    p.add_argument("--start", action="store_true", help="send START afterwards (set, load)")


def check(args) -> None:
    """The command line's own consistency, before any bus or file is opened."""
    needs_file = args.action in ("save", "load", "layout")
    if needs_file and not args.path:
        raise CliError(f"shape {args.action} needs a FILE")
    if not needs_file and args.path:
        raise CliError(f"unexpected {args.path!r}: give an action (save, load, layout) before a FILE")
    has_shape = args.zernike or args.flat is not None or args.file
    if args.action == "set" and not has_shape:
        raise CliError("one of the arguments --zernike --flat --file is required")
    if args.action != "set" and has_shape:
        raise CliError(f"shape {args.action} takes no --zernike, --flat or --file")
    from remnant import shapes

    if args.action in ("save", "load"):
        try:
            shapes.shape_format(args.path)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    if args.action == "load":
        input_file(args.path)
    if args.action in ("save", "layout"):
        output_file(args.path)


def read_layout(path: str):
    from remnant import layout

    try:
        return layout.read(path)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def node_grid(args, node: int, channels: int):
    """The one-node grid layout (CliError when --rows does not divide the channels)."""
    from remnant import layout

    try:
        return layout.grid([node], channels, args.rows)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def targets_for(args, lay):
    """The targets of every actuator of ``lay`` (its order); CliError when the shape does not fit."""
    from remnant import shapes
    from remnant.can.client import TARGET_MAX, TARGET_MIN

    try:
        if args.zernike:
            n, m = args.zernike
            t = shapes.zernike_at(n, m, *lay.pupil(), amplitude=args.amplitude,
                                  offset=args.offset, outside=args.outside)
        elif args.flat is not None:
            t = shapes.flat_map(len(lay), args.flat + args.offset)
        else:
            t = shapes.file_map(args.file, len(lay)) + args.offset
    except OSError as exc:
        raise CliFailure(f"{args.file}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if t.min() < TARGET_MIN or t.max() > TARGET_MAX:
        raise CliError(f"shape leaves [-2, 2): min {t.min():g}, max {t.max():g}")
    return t


def send(c, per_node: dict, start: bool, grid: str = "") -> None:
    """SetTargets to every node of ``per_node`` (node -> [(channel, target)]), then START each."""
    for node, items in sorted(per_node.items()):
        c.set_targets(node, items)
        vals = [t for _, t in items]
        print(f"node {node}: {len(items)} targets{grid}, min {min(vals):+.4f} max {max(vals):+.4f}")
        if not start:
            print(hold_target_note(c, node))
    if start:
        for node in sorted(per_node):
            start_channels(c, node)


def run(args):
    check(args)
    if args.action == "layout":
        return write_layout(args)
    if args.action == "load":
        return load(args)
    if args.action == "save":
        return save(args)
    lay = read_layout(args.layout) if args.layout else None
    t = None
    if lay is None and args.channels_count:  # checked before the bus is opened
        lay = node_grid(args, args.node, args.channels_count)
    if lay is not None:
        t = targets_for(args, lay)
    nodes = lay.nodes() if args.layout else [args.node]
    with connect(args, nodes) as c:
        if lay is None:
            channels = int(c.heartbeat(args.node, timeout=max(1.0, args.timeout))["Channels"])
            lay = node_grid(args, args.node, channels)
            t = targets_for(args, lay)
        per_node: dict[int, list] = {}
        for n, ch, v in zip(lay.node, lay.channel, t):
            per_node.setdefault(int(n), []).append((int(ch), float(v)))
        grid = "" if args.layout else f" ({int(lay.y.max() - lay.y.min()) + 1}x{int(lay.x.max() - lay.x.min()) + 1})"
        send(c, per_node, args.start, grid)
    return 0


def write_layout(args) -> int:
    from remnant import layout

    try:
        lay = layout.grid(args.nodes, args.channels_count or 256, args.rows)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    layout.write(args.path, lay)
    print(f"{args.path}: {len(lay)} actuators on nodes {','.join(map(str, lay.nodes()))}")
    return 0


def save(args) -> int:
    """Every channel of the layout's nodes (or --node) as the node says it is, with its position."""
    from remnant import shapes

    lay = read_layout(args.layout) if args.layout else None
    nodes = lay.nodes() if lay is not None else [args.node]
    rows, notes = [], []
    with connect(args, nodes) as c:
        for node in nodes:
            got, why = channel_view(c, node, extras=("target",))
            rows += got
            notes += why
    if lay is None:
        lay = node_grid(args, args.node, len(rows))
    where = {(int(n), int(ch)): (float(x), float(y)) for n, ch, x, y in zip(lay.node, lay.channel, lay.x, lay.y)}
    for r in rows:
        r["x"], r["y"] = where.get((r["node"], r["channel"]), (None, None))
    shapes.save_shape(args.path, rows)
    for note in notes:
        print(note)
    print(f"{args.path}: {len(rows)} channels of node(s) {','.join(map(str, nodes))}")
    return 0


def load(args) -> int:
    from remnant import shapes
    from remnant.can.client import TARGET_MAX, TARGET_MIN

    try:
        rows = shapes.load_shape(args.path)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    from remnant.layout import CHANNEL_MAX
    from remnant.wire import MAX_NODES

    per_node: dict[int, list] = {}
    for r in rows:
        if not (0 <= r["node"] < MAX_NODES and 0 <= r["channel"] <= CHANNEL_MAX):
            raise CliError(f"{args.path}: node {r['node']} channel {r['channel']} outside "
                           f"nodes 0..{MAX_NODES - 1}, channels 0..{CHANNEL_MAX}")
        if not TARGET_MIN <= r["target"] <= TARGET_MAX:
            raise CliError(f"{args.path}: target {r['target']:g} of node {r['node']} channel "
                           f"{r['channel']} outside [-2, 2)")
        per_node.setdefault(r["node"], []).append((r["channel"], r["target"]))
    with connect(args, sorted(per_node)) as c:
        send(c, per_node, args.start)
    return 0
