# One recorded topic in a dob_tools recorder status report (see RecorderStatus).

string name                     # fully qualified topic name
string type                     # pkg/msg/Type
int32 matched_publishers        # publishers the recorder's subscription is matched with now
uint64 received                 # messages taken from DDS so far
uint64 written                  # messages handed to the MCAP file so far
uint64 lost                     # messages known lost: max(lost_dds, lost_sequence) + lost_queue
uint64 lost_dds                 # DDS sample-lost events (rmw message_lost)
uint64 lost_sequence            # gaps in per-publisher sequence numbers
uint64 lost_queue               # taken but dropped: the writer fell max_queue behind
