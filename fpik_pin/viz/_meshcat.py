"""meshcat, imported once for the viewer modules (its import warns about pyzmq's API)."""

import warnings

with warnings.catch_warnings():
    # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop; nothing to act on.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation

__all__ = ["Animation", "meshcat", "mg"]
