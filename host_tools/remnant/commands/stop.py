"""``remnant stop``: STOP (finish the current pulse, then hold) on a node's channels (acked)."""
from remnant.commands._operator import channel_command

NAME = "stop"
HELP = "stop the selected channels of a node (finish the current pulse, hold)"

add_arguments, run = channel_command("STOP")
