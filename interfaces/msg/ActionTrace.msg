# Outcome of one action run, published on the owner's trace topic.
# Event that triggered the run ("" when the action was executed directly).
string event
# Its id (Event.id; "" when executed directly): names need not be unique, ids are.
string event_id
# Reception id of the trigger (unique per message on the owner's blackboard).
string trigger_id
# Action name (qualified method name).
string action
# Fully qualified name of the node that ran the action.
string owner
builtin_interfaces/Time start
builtin_interfaces/Time end
bool success
# JSON of the returned value when success is true, else of the error
# ({"type": ..., "message": ...}).
string result_json
string error_json
