# How a run stands or ended: published once when it ends.
std_msgs/Header header
string command      # follow | manipulate | collect
string status       # running | closed | lost | finished | budget | failed | stopped
string reason       # why it stopped, in words
string error        # the device or model error of a failed run; empty otherwise
uint32 n_taps
uint32 n_decisions
