"""``remnant abort``: ABORT (ramp every selected channel to 0 V now), acked."""
from remnant.commands._operator import channel_command

NAME = "abort"
HELP = "abort: ramp the selected channels of a node to 0 V now"

add_arguments, run = channel_command("ABORT")
