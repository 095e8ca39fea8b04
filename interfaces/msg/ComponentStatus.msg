# Health of a component, with the status codes of the original Sugarcoat.
uint8 STATUS_HEALTHY=0
uint8 STATUS_FAILURE_ALGORITHM_LEVEL=1
uint8 STATUS_FAILURE_COMPONENT_LEVEL=2
uint8 STATUS_FAILURE_SYSTEM_LEVEL=3
uint8 STATUS_GENERAL_FAILURE=4

uint8 status
string msg
# What failed: topics, components and algorithms named by the failure.
string[] src_topics
string[] src_components
string[] src_algorithms
