"""relit: the Python client of the relit relighting service (proto/README.md).

    import relit

    with relit.connect("127.0.0.1:7878") as client, client.open("demo.exr") as session:
        session.set_rig(pathlib.Path("examples/rigs/demo.json"))
        session.edit("key", intensity=30)
        frame = session.frame()
        frame.array        # (H, W, 4) uint8
        frame.save("key.png")
"""
from .client import PROTOCOL_VERSION, CacheEntry, Client, ServerInfo, connect
from .errors import RelitError
from .frame import FORMATS, Frame, PickResult, Placement, ShadowInfo
from .jobs import FarmTask, Job, JobOutput, JobSpec, JobWatch
from .session import Session
from .values import CLEAR

__version__ = "0.1.0"

__all__ = [
    "CLEAR",
    "CacheEntry",
    "PROTOCOL_VERSION",
    "Client",
    "FORMATS",
    "FarmTask",
    "Frame",
    "Job",
    "JobOutput",
    "JobSpec",
    "JobWatch",
    "PickResult",
    "Placement",
    "RelitError",
    "ServerInfo",
    "Session",
    "ShadowInfo",
    "connect",
]
