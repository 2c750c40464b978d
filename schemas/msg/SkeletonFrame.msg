# One body-tracker frame: every joint of one tracked body, in the camera frame.
# The joint names of `layout` are in the file's metadata record "layout.<layout>".
uint8 NOT_TRACKED=0
uint8 INFERRED=1
uint8 TRACKED=2

std_msgs/Header header   # stamp: device time of the frame; frame_id: the camera frame
uint64 body_id           # the tracker's id of this body (Kinect v2 TrackingId)
string layout            # joint layout name, e.g. "kinect_v2"
float32[] positions      # metres, camera frame: x, y, z of each joint in layout order (3 per joint)
uint8[] tracking_state   # one per joint: NOT_TRACKED, INFERRED or TRACKED
