"""An Intel RealSense RGB-D camera through pyrealsense2 (``camera: {type: realsense}``), an optional extra:
``pip install 'gws[realsense]'``. The options are in :mod:`gws.hal.realsense.options`, the driver and its
builder in :mod:`gws.hal.realsense.device`; pyrealsense2 is imported only when the builder runs."""
