"""topos.Session: one robot's Navigate stream from Python.

send() hands a frame to the stream and waits while `window` frames are
unacknowledged (the server acknowledges at least every window / 2 frames);
events() yields the server's topos.v1.NavigateEvent messages as they come
(they are buffered until read, so a program may read them after the walk);
close() half-closes, so the server closes the robot's last place, and waits
for the stream to end. A dropped connection ends the session with an Error;
`resume_token` then opens it again where the server left it
(Client.session(..., resume_token=..., last_decision_id=...)); the C++
client library does that by itself. The server then sends again the
session's decisions (PlaceLearned / PlaceRecognized) above
`last_decision_id`, so one committed just before a crash is not lost;
`last_decision_id` is the highest decision_id events() yielded, and
events() never yields a decision_id at or below it twice.

send_descriptor() sends a descriptor the robot computed itself instead of
an image (robots on thin radio links): a numpy float array in the map's
layout, tagged with the map's descriptor fingerprint, which the server
checks (a frame of another configuration is refused with a FrameError
naming frame.precomputed_descriptor.config_fingerprint). The session
fetches the fingerprint once with GetMap; a robot that states the one its
descriptors were computed for (`fingerprint=`) is told of a mismatch before
a frame is sent.

Thread-safety: send(), send_descriptor() and close() from one thread,
events() from any one thread (it may be another).
"""

import collections
import queue
import threading
import time

import grpc

from topos.client import Error, descriptor_frame, encoded_frame
from topos.v1 import navigate_pb2

_END = object()


class Session:
    def __init__(self, client, stub, map_name, robot_id, resume_token="", window=256,
                 last_decision_id=0):
        if window < 1:
            raise ValueError("window must be >= 1")
        self._window = window
        self._requests = queue.Queue()
        self._events = queue.Queue()
        self._lock = threading.Condition()
        self._unacknowledged = collections.deque()  # sequence numbers sent, not yet acknowledged
        self._sequence = 0
        self._ended = False
        self._error = None
        self._client = client
        self._map_name = map_name
        self._fingerprint = None  # the map's, fetched by the first send_descriptor()
        self._opened = False
        self._closed = False
        self.resume_token = ""
        self.session_name = ""
        self.last_acknowledged = 0
        self.last_decision_id = last_decision_id
        open_session = navigate_pb2.OpenSession(map=map_name, robot_id=robot_id,
                                                resume_token=resume_token,
                                                acknowledgement_window=window,
                                                last_decision_id=last_decision_id)
        self._requests.put(navigate_pb2.NavigateRequest(open=open_session))
        self._call = stub.Navigate(self._outgoing(), metadata=client.metadata(map_name))
        self._reader = threading.Thread(target=self._read, name="topos-session-reader", daemon=True)
        self._reader.start()
        # The session is open once SessionOpened arrives (an unknown map or
        # a bad robot id ends the stream instead).
        with self._lock:
            deadline = time.monotonic() + client.timeout
            while not self._opened and not self._ended:
                if not self._lock.wait(timeout=max(0.0, deadline - time.monotonic())):
                    self._call.cancel()
                    raise Error(grpc.StatusCode.DEADLINE_EXCEEDED, "the server did not open the session")
            if self._error is not None:
                raise self._error
            if not self._opened:
                raise Error(grpc.StatusCode.INTERNAL, "the stream ended before the session opened")
            if resume_token:
                self._sequence = self.last_acknowledged

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self._call.cancel()  # keep the session for a resume

    def _outgoing(self):
        while True:
            request = self._requests.get()
            if request is _END:
                return
            yield request

    def _read(self):
        try:
            for event in self._call:
                with self._lock:
                    if event.decision_id:
                        if event.decision_id <= self.last_decision_id:
                            continue  # a decision sent again after a resume, already yielded
                        self.last_decision_id = event.decision_id
                    if event.HasField("session_opened"):
                        self.resume_token = event.session_opened.resume_token
                        self.session_name = event.session_opened.session
                        self._acknowledge(event.session_opened.last_processed_sequence_number)
                        self._opened = True
                    elif event.HasField("acknowledgement"):
                        self._acknowledge(event.acknowledgement.sequence_number)
                    self._lock.notify_all()
                self._events.put(event)
        except grpc.RpcError as e:
            with self._lock:
                self._error = Error(e.code(), e.details())
        finally:
            with self._lock:
                self._ended = True
                self._lock.notify_all()
            self._events.put(_END)

    def _acknowledge(self, sequence_number):
        self.last_acknowledged = max(self.last_acknowledged, sequence_number)
        while self._unacknowledged and self._unacknowledged[0] <= self.last_acknowledged:
            self._unacknowledged.popleft()

    def send(self, image, sequence_number=None):
        """Sends one frame: JPEG/PNG bytes, or a uint8 numpy image (BGR as
        OpenCV has it, or grey). Sequence numbers count from 1 unless given
        (they must grow). Returns the frame's sequence number."""
        return self._send(encoded_frame(0, image), sequence_number)

    def send_descriptor(self, values, value_mean, value_variance, has_hue=True,
                        sequence_number=None, fingerprint=None):
        """Sends one frame as a precomputed descriptor (see
        topos.descriptor_frame for the arguments; ValueError for values the
        server would refuse). `fingerprint`: the configuration the robot
        computed `values` for; FAILED_PRECONDITION, and nothing sent, when it
        is not the map's. Returns the frame's sequence number."""
        if self._fingerprint is None:
            self._fingerprint = self._client.descriptor_fingerprint(self._map_name)
        if fingerprint is not None and fingerprint != self._fingerprint:
            raise Error(grpc.StatusCode.FAILED_PRECONDITION,
                        f"the descriptors were computed for configuration {fingerprint:016x}; "
                        f"{self._map_name}'s descriptors have {self._fingerprint:016x}")
        return self._send(descriptor_frame(0, values, self._fingerprint, value_mean,
                                           value_variance, has_hue), sequence_number)

    def _send(self, frame, sequence_number):
        # `frame` is made (and its content checked) before a sequence number
        # is taken: a refused image or descriptor is not a frame of the stream.
        if self._closed:
            raise Error(grpc.StatusCode.FAILED_PRECONDITION, "the session is closed")
        with self._lock:
            while len(self._unacknowledged) >= self._window and not self._ended:
                self._lock.wait()
            if self._ended:
                raise self._error or Error(grpc.StatusCode.FAILED_PRECONDITION,
                                           "the server closed the session")
            self._sequence = sequence_number if sequence_number is not None else self._sequence + 1
            self._unacknowledged.append(self._sequence)
            sequence = self._sequence
        frame.sequence_number = sequence
        frame.capture_time.GetCurrentTime()
        self._requests.put(navigate_pb2.NavigateRequest(frame=frame))
        return sequence

    def events(self, timeout=None):
        """The server's events in order, until the stream ends (or until
        `timeout` seconds pass without one). Raises the stream's Error at
        the end if it failed."""
        while True:
            try:
                event = self._events.get(timeout=timeout)
            except queue.Empty:
                return
            if event is _END:
                self._events.put(_END)  # later calls end at once too
                if self._error is not None:
                    raise self._error
                return
            yield event

    def close(self):
        """Half-closes and waits for the stream's end; raises its Error."""
        if not self._closed:
            self._closed = True
            self._requests.put(_END)
        self._reader.join()
        if self._error is not None:
            raise self._error
