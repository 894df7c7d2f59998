"""The Fetch arm through rosbridge: our own rosbridge v2 client (``transport``), the ROS message codec
(``protocol``) and the arm backend (``rosbridge``), with no ROS or roslibpy on this machine."""
