"""``remnant start``: START remnant control on a node's channels (acked)."""
from remnant.commands._operator import channel_command

NAME = "start"
HELP = "start iterating the selected channels of a node towards their targets"

add_arguments, run = channel_command("START")
