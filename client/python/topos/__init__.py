"""Topos from Python: map CRUD and a robot's Navigate session.

    import topos
    client = topos.Client("127.0.0.1:50051")
    client.create_map("lab", display_name="The lab")
    with client.session("lab", robot_id="r1") as session:
        for image in camera_frames():          # numpy arrays (OpenCV's BGR) or JPEG/PNG bytes
            session.send(image)
        for event in session.events():         # topos.v1.NavigateEvent messages
            if event.HasField("place_recognized"):
                print(event.place_recognized.place)
    print(client.list_places("lab"))
    client.set_map_state("lab", "read-only", reason="survey done")

A robot that computes its own descriptors sends them instead of images:
session.send_descriptor(values, value_mean, value_variance), the values a
numpy float array in the map's layout; the session tags them with the map's
descriptor fingerprint, which the server checks.

Built by CMake into build/python (with the generated topos.v1 stubs); use
Debian's /usr/bin/python3 with PYTHONPATH=build/python. Errors are
topos.Error (a grpc.RpcError's code and details).
"""

from topos.client import Client, Error, descriptor_frame, encoded_frame
from topos.session import Session

__all__ = ["Client", "Error", "Session", "descriptor_frame", "encoded_frame"]
