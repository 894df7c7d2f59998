"""A PrimeSense-class RGB-D camera (Carmine 1.08/1.09, Asus Xtion, Kinect 1: the paper's camera) through OpenNI2
(``camera: {type: openni2}``), an optional extra: ``pip install 'gws[openni2]'`` and the native library from the
OS (``apt install libopenni2-0 libopenni2-dev``). The options are in :mod:`gws.hal.openni2.options`, the driver
and its builder in :mod:`gws.hal.openni2.device`; the ``openni`` package is imported only when the builder runs."""
