"""The Fetch arm through rosbridge: our own rosbridge v2 client (``transport``), the ROS messages
(``messages``), the options of the Fetch arm types (``options``) and the trajectory executor of the real arm
(``rosbridge``; the motion planner in front of it is the planners'), with no ROS or roslibpy on this machine."""
