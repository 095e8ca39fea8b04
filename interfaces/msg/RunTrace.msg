# One completed run of an event (a trigger and the outcomes of its actions, in order), published
# by its owner's engine on /aiosugar/runs when the run completes, while something subscribes.
# Fully qualified name of the node whose engine ran it.
string owner
# The owner's run number: 1, 2, ... for each run it completes, in completion order (it starts
# again at 1 in a new process); a number skipped is a run whose trace was lost.
uint64 seq
string event
string event_id
# Reception ids of the trigger's messages ("" for a callable event's trigger).
string trigger_id
builtin_interfaces/Time start
ActionTrace[] actions
