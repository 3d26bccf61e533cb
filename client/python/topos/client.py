"""topos.Client: the map API (create, get, list, delete maps; map states;
list and get places; recognize; health) and the factory of Navigate sessions.

Every call carries a deadline (`timeout` seconds) and the map routing header
`x-topos-map` a proxy in front of several servers routes on. Thread-safe:
one channel, gRPC's stubs are thread-safe.
"""

import math
import os
import uuid

import grpc

from topos.v1 import map_pb2, navigate_pb2, place_pb2, topos_service_pb2, topos_service_pb2_grpc


class Error(Exception):
    """A failed call: `code` is a grpc.StatusCode, `details` the server's message."""

    def __init__(self, code, details):
        super().__init__(f"{code.name}: {details}")
        self.code = code
        self.details = details


def _map_name(map_id):
    return map_id if map_id.startswith("maps/") else f"maps/{map_id}"


def _map_id(name):
    return name[len("maps/"):].split("/")[0] if name.startswith("maps/") else name


def encoded_frame(sequence_number, image):
    """A topos.v1.Frame from JPEG/PNG bytes or a numpy image (H x W x 3 BGR,
    as OpenCV gives it, or H x W grey, uint8)."""
    frame = navigate_pb2.Frame(sequence_number=sequence_number)
    if isinstance(image, (bytes, bytearray, memoryview)):
        # Width and height 0: the server reads them from the file's header.
        frame.encoded_image.data = bytes(image)
        return frame
    shape = getattr(image, "shape", None)
    if shape is None or getattr(image, "dtype", None) is None or str(image.dtype) != "uint8":
        raise TypeError("a frame is JPEG/PNG bytes or a uint8 numpy array")
    if len(shape) == 3 and shape[2] == 3:
        pixel_format = navigate_pb2.PIXEL_FORMAT_BGR8
    elif len(shape) == 2:
        pixel_format = navigate_pb2.PIXEL_FORMAT_MONO8
    else:
        raise TypeError(f"a numpy frame is H x W x 3 (BGR) or H x W (grey), not {shape}")
    frame.raw_image.width = shape[1]
    frame.raw_image.height = shape[0]
    frame.raw_image.pixel_format = pixel_format
    frame.raw_image.data = image.tobytes()  # C order: rows top to bottom, no padding
    return frame


# The largest descriptor value the server accepts (descriptor.proto).
_MAX_DESCRIPTOR_VALUE = 1e6


def descriptor_frame(sequence_number, values, fingerprint, value_mean, value_variance,
                     has_hue=True):
    """A topos.v1.Frame carrying a precomputed descriptor: `values` a 1-D
    sequence of floats (a numpy float array, say) in the map's descriptor
    layout, tagged with `fingerprint` (the map's descriptor_fingerprint).
    `value_mean` and `value_variance` are the frame's informativeness
    statistics (mean and variance of V in [0, 1] over the bubble cells);
    `has_hue` whether the values carry the hue block. ValueError for values
    the server would refuse anyway (not 1-D, empty, not finite, outside
    [0, 1e6]) or statistics outside [0, 1]."""
    shape = getattr(values, "shape", None)
    if shape is not None and len(shape) != 1:
        raise ValueError(f"a descriptor is one row of values, not an array of shape {shape}")
    values = [float(v) for v in values]
    if not values:
        raise ValueError("a descriptor has at least one value")
    for i, v in enumerate(values):
        if not (math.isfinite(v) and 0.0 <= v <= _MAX_DESCRIPTOR_VALUE):
            raise ValueError(f"descriptor value {i} is {v}; values are finite and in [0, 1e6]")
    for name, v in (("value_mean", value_mean), ("value_variance", value_variance)):
        if not (math.isfinite(float(v)) and 0.0 <= float(v) <= 1.0):
            raise ValueError(f"{name} is {v}; it is in [0, 1]")
    frame = navigate_pb2.Frame(sequence_number=sequence_number)
    d = frame.precomputed_descriptor
    d.values.extend(values)
    d.config_fingerprint = fingerprint
    d.value_mean = float(value_mean)
    d.value_variance = float(value_variance)
    d.has_hue = bool(has_hue)
    return frame


_MAP_STATES = {
    "active": map_pb2.MAP_STATE_ACTIVE,
    "moving": map_pb2.MAP_STATE_MOVING,
    "read-only": map_pb2.MAP_STATE_READ_ONLY,
    "read_only": map_pb2.MAP_STATE_READ_ONLY,
}


def _map_state(state):
    if isinstance(state, str):
        if state.lower() not in _MAP_STATES:
            raise ValueError(f"unknown map state {state!r} (active, moving or read-only)")
        return _MAP_STATES[state.lower()]
    if state not in _MAP_STATES.values():
        raise ValueError(f"unknown map state {state!r} (a topos.v1.MapState other than UNSPECIFIED)")
    return state


_SERVING = 1  # grpc.health.v1.HealthCheckResponse.ServingStatus.SERVING


def _health_status(data):
    """HealthCheckResponse.status (field 1, a varint) from its wire bytes."""
    pos = 0
    while pos < len(data):
        key, pos = _varint(data, pos)
        if key == (1 << 3):  # field 1, wire type 0
            return _varint(data, pos)[0]
        if key & 7 != 0:
            break  # no other field of this message is length-delimited
        pos = _varint(data, pos)[1]
    return 0  # UNKNOWN


def _varint(data, pos):
    value, shift = 0, 0
    while True:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, pos


def _read(path, what):
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise ValueError(f"{what}: cannot read {path}: {e.strerror}") from None


def _token(token, token_file):
    if token and token_file:
        raise ValueError("give token or token_file, not both")
    if token_file:
        token = _read(token_file, "token_file").decode("ascii", "replace").split("\n")[0]
    elif not token:
        token = os.environ.get("TOPOS_TOKEN", "")
    token = token.strip()
    if any(not 0x21 <= ord(c) <= 0x7E for c in token):
        raise ValueError("the token is not printable ASCII")
    return token


class Client:
    """A connection to one Topos server."""

    def __init__(self, target, timeout=10.0, metadata=(), tls_ca=None, tls_cert=None,
                 tls_key=None, token=None, token_file=None):
        """`tls_ca` (a PEM file: the CA that signed the server's certificate)
        makes the channel TLS; `tls_cert`/`tls_key` add a client certificate
        for servers that ask for one. The bearer token is `token`, else the
        first line of `token_file`, else $TOPOS_TOKEN, sent as
        "authorization: Bearer" metadata on every call. Without tls_ca it
        travels in the clear: only for loopback or a network the server was
        told to trust (--allow-insecure)."""
        options = [
            # Robots on Wi-Fi: notice a dead link within 20 s; the server
            # accepts pings 10 s apart or more.
            ("grpc.keepalive_time_ms", 15000),
            ("grpc.keepalive_timeout_ms", 5000),
            ("grpc.http2.max_pings_without_data", 0),
            ("grpc.max_send_message_length", 64 << 20),
            ("grpc.max_receive_message_length", 64 << 20),
        ]
        self.target = target
        self.timeout = timeout
        self._metadata = tuple(metadata)
        token = _token(token, token_file)
        if token:
            # After the caller's metadata, so a routing header never hides it.
            self._metadata = self._metadata + (("authorization", "Bearer " + token),)
        if tls_ca:
            if (tls_cert is None) != (tls_key is None):
                raise ValueError("tls_cert and tls_key go together")
            credentials = grpc.ssl_channel_credentials(
                root_certificates=_read(tls_ca, "tls_ca"),
                private_key=_read(tls_key, "tls_key") if tls_key else None,
                certificate_chain=_read(tls_cert, "tls_cert") if tls_cert else None)
            self._channel = grpc.secure_channel(target, credentials, options=options)
        else:
            if tls_cert or tls_key:
                raise ValueError("tls_cert needs tls_ca (the server's CA)")
            self._channel = grpc.insecure_channel(target, options=options)
        self._stub = topos_service_pb2_grpc.ToposStub(self._channel)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def metadata(self, name=""):
        """The call metadata for a call that names `name` (a map id or name)."""
        routing = (("x-topos-map", _map_id(name)),) if name else ()
        return self._metadata + routing

    def _call(self, method, request, name=""):
        try:
            return method(request, timeout=self.timeout, metadata=self.metadata(name))
        except grpc.RpcError as e:
            raise Error(e.code(), e.details()) from None

    # ---- maps ----
    def create_map(self, map_id, display_name="", config=None, request_id=None):
        """Creates maps/{map_id}; `config` is a topos.v1.MapConfig (unset
        fields take the map defaults). Returns the topos.v1.Map."""
        m = map_pb2.Map(display_name=display_name)
        if config is not None:
            m.config.CopyFrom(config)
        request = topos_service_pb2.CreateMapRequest(
            map_id=map_id, map=m, request_id=request_id or f"py-{uuid.uuid4().hex}")
        return self._call(self._stub.CreateMap, request, map_id)

    def get_map(self, map_id):
        return self._call(self._stub.GetMap, topos_service_pb2.GetMapRequest(name=_map_name(map_id)),
                          map_id)

    def get_or_create_map(self, map_id, config=None):
        try:
            return self.get_map(map_id)
        except Error as e:
            if e.code != grpc.StatusCode.NOT_FOUND:
                raise
        try:
            return self.create_map(map_id, config=config)
        except Error as e:
            if e.code != grpc.StatusCode.ALREADY_EXISTS:
                raise
            return self.get_map(map_id)  # another robot created it meanwhile

    def list_maps(self):
        """Every map (all pages), in name order."""
        maps, token = [], ""
        while True:
            response = self._call(self._stub.ListMaps,
                                  topos_service_pb2.ListMapsRequest(page_size=1000, page_token=token))
            maps.extend(response.maps)
            token = response.next_page_token
            if not token:
                return maps

    def delete_map(self, map_id):
        self._call(self._stub.DeleteMap, topos_service_pb2.DeleteMapRequest(name=_map_name(map_id)),
                   map_id)

    def set_map_state(self, map_id, state, reason=""):
        """Makes the map active, moving or read-only: `state` is "active",
        "moving", "read-only" or a topos.v1.MapState. While a map is moving
        or read-only the server refuses every write with FAILED_PRECONDITION
        naming the map (and `reason`, cleared when it becomes active); a
        moving map may not be deleted. Needs the admin role. Returns the
        topos.v1.Map."""
        request = topos_service_pb2.SetMapStateRequest(name=_map_name(map_id),
                                                       state=_map_state(state), reason=reason)
        return self._call(self._stub.SetMapState, request, map_id)

    # ---- places ----
    def list_places(self, map_id, full=False):
        """Every place of the map (all pages), topos.v1.Place messages in id
        order; `full` adds the means, the members and the thumbnail (a JPEG
        of at most 96x96 px, b"" for places learned from descriptors)."""
        view = place_pb2.PLACE_VIEW_FULL if full else place_pb2.PLACE_VIEW_BASIC
        places, token = [], ""
        while True:
            response = self._call(
                self._stub.ListPlaces,
                topos_service_pb2.ListPlacesRequest(parent=_map_name(map_id), page_size=1000,
                                                    page_token=token, view=view), map_id)
            places.extend(response.places)
            token = response.next_page_token
            if not token:
                return places

    def get_place(self, map_id, place_id, full=True):
        """One place (`place_id` its number); full view by default, as list_places."""
        view = place_pb2.PLACE_VIEW_FULL if full else place_pb2.PLACE_VIEW_BASIC
        name = f"{_map_name(map_id)}/places/{place_id}"
        return self._call(self._stub.GetPlace, topos_service_pb2.GetPlaceRequest(name=name, view=view),
                          map_id)

    def recognize(self, map_id, images):
        """Localises `images` (bytes or numpy frames of one place) without
        changing the map; a topos.v1.RecognizeResponse."""
        request = topos_service_pb2.RecognizeRequest(
            map=_map_name(map_id), frames=[encoded_frame(i + 1, im) for i, im in enumerate(images)])
        return self._call(self._stub.Recognize, request, map_id)

    def health(self):
        """True when the server reports SERVING (grpc.health.v1 Check of the
        whole server). Debian's python3-grpcio ships no grpc_health stubs, and
        generated ones would be a package named `grpc`, which grpcio owns; the
        two messages are tiny, so they are encoded here."""
        check = self._channel.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=lambda _: b"",  # HealthCheckRequest{service: ""}
            response_deserializer=_health_status)
        try:
            return check(None, timeout=self.timeout) == _SERVING
        except grpc.RpcError as e:
            raise Error(e.code(), e.details()) from None

    # ---- sessions ----
    def session(self, map_id, robot_id, resume_token="", window=256, last_decision_id=0):
        """Opens a Navigate session (topos.Session) of `robot_id` on the map."""
        from topos.session import Session
        return Session(self, self._stub, _map_name(map_id), robot_id, resume_token, window,
                       last_decision_id)

    def descriptor_fingerprint(self, map_id):
        """The fingerprint descriptors sent to the map must carry (the map's
        descriptor_fingerprint: its illumination method, filter bank and
        camera geometry)."""
        return self.get_map(map_id).descriptor_fingerprint
