"""Intel RealSense cameras and their recordings through librealsense (`pyrealsense2`, the
optional `camera` extra): a live device or a recording played through the same stream code
(`stream.py`), recordings told from other ROS bags by their layout (`recording.py`), and a
writer of real RealSense recordings from a prepared sequence's frames (`recorder.py`, for
tests and benchmarks: librealsense's software device and recorder, no camera needed)."""
