# State of a dob_tools recorder (published on ~/status: reliable, transient local, depth 1;
# on every change of a matched-publisher count, a loss or a state change, and about 1 Hz).

builtin_interfaces/Time stamp   # wall-clock time of this report
string output                   # bag directory
uint8 STATE_STARTING = 0
uint8 STATE_RECORDING = 1
uint8 STATE_CLOSED = 2          # bag finished (SIGINT/SIGTERM): complete and readable
uint8 STATE_FAILED = 3          # write error: see error; what was written is recoverable
uint8 state
uint64 received                 # messages taken from DDS, all topics
uint64 written                  # messages handed to the MCAP file, all topics
uint64 queued                   # received but not yet written
uint64 lost                     # sum of the topics' lost counts
string error                    # reason of STATE_FAILED ("" otherwise)
RecorderTopicStatus[] topics    # one per recorded topic, in order of subscription
