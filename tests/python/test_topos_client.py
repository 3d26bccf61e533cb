"""The `topos` Python module against a real topos-server process: map CRUD,
map states, a Navigate session of numpy frames, one of PNG files (topos-sim's
walk) and one of precomputed descriptors, the events they yield, places
(with their thumbnails), recognition and health.

Run by ctest (python_topos_client) with Debian's /usr/bin/python3,
PYTHONPATH=build/python and TOPOS_BINARY_DIR=build; exits 77 (skipped) when
python3-grpcio, python3-protobuf or python3-numpy is missing.
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

try:
    import grpc
    import numpy
    import topos
    from topos.v1 import map_pb2
except ImportError as e:  # pragma: no cover - the skip path
    print(f"SKIP: {e} (install python3-grpcio python3-protobuf python3-numpy; "
          "PYTHONPATH=build/python)")
    sys.exit(77)

BINARY_DIR = os.environ.get("TOPOS_BINARY_DIR", "build")


class Server:
    """topos-server on 127.0.0.1:0 with a fresh data directory (and `flags`)."""

    def __init__(self, flags=(), directory=None):
        self.dir = directory or tempfile.mkdtemp(prefix="topos-py-")
        self.process = subprocess.Popen(
            [os.path.join(BINARY_DIR, "bin", "topos-server"), "--listen", "127.0.0.1:0",
             "--data-dir", os.path.join(self.dir, "db"), "--worker-threads", "2", *flags],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for line in self.process.stdout:
            match = re.search(r"listening on port (\d+)", line)
            if match:
                self.target = f"127.0.0.1:{match.group(1)}"
                return
        raise RuntimeError("topos-server did not start")

    def stop(self):
        self.process.kill()
        self.process.wait()
        shutil.rmtree(self.dir, ignore_errors=True)


def textured_frames(count, seed):
    """Well-lit, textured BGR frames of two scenes (uint8, 240 x 320)."""
    rng = numpy.random.default_rng(seed)
    scenes = [rng.integers(40, 220, size=(24, 32, 3), dtype=numpy.uint8) for _ in range(2)]
    frames = []
    for i in range(count):
        base = numpy.kron(scenes[i * 2 // count], numpy.ones((10, 10, 1), dtype=numpy.uint8))
        noise = rng.integers(0, 6, size=base.shape, dtype=numpy.uint8)
        frames.append(numpy.ascontiguousarray(base + noise))
    return frames


class ToposClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = Server()
        cls.client = topos.Client(cls.server.target)
        cls.walk = os.path.join(cls.server.dir, "walk")
        subprocess.run([os.path.join(BINARY_DIR, "bin", "topos-sim"), "--out", cls.walk,
                        "--condition", "cloudy", "--frames", "48", "--width", "320",
                        "--height", "240"], check=True, stdout=subprocess.DEVNULL)

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        cls.server.stop()

    def walk_files(self):
        return [open(os.path.join(self.walk, f), "rb").read()
                for f in sorted(os.listdir(self.walk)) if f.endswith(".png")]

    def test_map_crud(self):
        config = map_pb2.MapConfig()
        config.memory.recognition_threshold = 1.5
        created = self.client.create_map("crud", display_name="From Python", config=config)
        self.assertEqual(created.name, "maps/crud")
        self.assertAlmostEqual(created.config.memory.recognition_threshold, 1.5)
        self.assertEqual(self.client.get_map("crud").display_name, "From Python")
        self.assertIn("maps/crud", [m.name for m in self.client.list_maps()])
        self.assertEqual(self.client.get_or_create_map("crud").name, "maps/crud")
        with self.assertRaises(topos.Error) as taken:
            self.client.create_map("crud")
        self.assertEqual(taken.exception.code, grpc.StatusCode.ALREADY_EXISTS)
        self.client.delete_map("crud")
        with self.assertRaises(topos.Error) as gone:
            self.client.get_map("crud")
        self.assertEqual(gone.exception.code, grpc.StatusCode.NOT_FOUND)
        self.assertIn("not found", gone.exception.details)

    def test_numpy_frames_stream_and_every_one_is_acknowledged(self):
        self.client.get_or_create_map("numpy")
        frames = textured_frames(40, seed=7)
        with self.client.session("numpy", robot_id="py-robot", window=4) as session:
            for frame in frames:
                session.send(frame)
            session.send(frames[0][:, :, 1].copy())  # a grey frame too
        events = list(session.events())
        self.assertTrue(events[0].HasField("session_opened"))
        self.assertTrue(session.resume_token)
        results = [e.frame_result for e in events if e.HasField("frame_result")]
        self.assertEqual([r.sequence_number for r in results], list(range(1, 42)))
        self.assertFalse([e for e in events if e.HasField("frame_error")])
        self.assertEqual(session.last_acknowledged, 41)
        self.assertEqual(self.client.get_map("numpy").frame_count, 41)

    def test_files_learn_places_then_recognize(self):
        self.client.get_or_create_map("walk")
        with self.client.session("walk", robot_id="py-walker") as session:
            for data in self.walk_files():
                session.send(data)
        events = list(session.events())
        detected = [e for e in events if e.HasField("place_detected")]
        learned = [e for e in events if e.HasField("place_learned")]
        self.assertGreaterEqual(len(detected), 1)
        self.assertGreaterEqual(len(learned), 1)
        places = self.client.list_places("walk")
        self.assertEqual(len(places), len(learned))
        self.assertEqual(list(places[0].contributing_robots), ["py-walker"])
        full = self.client.get_place("walk", 1)
        self.assertEqual(len(full.members), full.member_count)
        first = detected[0].place_detected
        frames = self.walk_files()[first.first_sequence_number - 1:first.last_sequence_number]
        answer = self.client.recognize("walk", frames)
        self.assertGreaterEqual(len(answer.query_subplaces), 1)
        self.assertEqual(len(self.client.list_places("walk")), len(places))  # nothing learned

    def test_bad_frames_and_unknown_maps(self):
        self.client.get_or_create_map("bad")
        with self.client.session("bad", robot_id="py-bad") as session:
            session.send(b"not an image")
        errors = [e.frame_error for e in session.events() if e.HasField("frame_error")]
        self.assertEqual(len(errors), 1)
        self.assertEqual(errors[0].field, "frame.encoded_image.data")
        with self.assertRaises(topos.Error) as unknown:
            self.client.session("no-such-map", robot_id="py")
        self.assertEqual(unknown.exception.code, grpc.StatusCode.NOT_FOUND)
        with self.assertRaises(TypeError):
            topos.client.encoded_frame(1, "a string")

    def test_map_states_refuse_and_allow_writes(self):
        self.client.get_or_create_map("frozen")
        read_only = self.client.set_map_state("frozen", "read-only", reason="survey done")
        self.assertEqual(read_only.state, map_pb2.MAP_STATE_READ_ONLY)
        self.assertEqual(read_only.state_reason, "survey done")
        self.assertEqual(self.client.get_map("frozen").state, map_pb2.MAP_STATE_READ_ONLY)
        with self.assertRaises(topos.Error) as refused:
            self.client.session("frozen", robot_id="py-late")
        self.assertEqual(refused.exception.code, grpc.StatusCode.FAILED_PRECONDITION)
        self.assertIn("frozen", refused.exception.details)
        moving = self.client.set_map_state("frozen", map_pb2.MAP_STATE_MOVING, reason="to b")
        self.assertEqual(moving.state, map_pb2.MAP_STATE_MOVING)
        with self.assertRaises(topos.Error) as undeletable:
            self.client.delete_map("frozen")
        self.assertEqual(undeletable.exception.code, grpc.StatusCode.FAILED_PRECONDITION)
        active = self.client.set_map_state("frozen", "active")
        self.assertEqual(active.state, map_pb2.MAP_STATE_ACTIVE)
        self.assertEqual(active.state_reason, "")  # cleared
        with self.client.session("frozen", robot_id="py-late") as session:
            session.send(textured_frames(1, seed=3)[0])
        self.assertTrue([e for e in session.events() if e.HasField("frame_result")])
        for bad in ("frozen-solid", map_pb2.MAP_STATE_UNSPECIFIED, 42):
            with self.assertRaises(ValueError):
                self.client.set_map_state("frozen", bad)
        with self.assertRaises(topos.Error) as unknown:
            self.client.set_map_state("no-such-map", "active")
        self.assertEqual(unknown.exception.code, grpc.StatusCode.NOT_FOUND)

    def test_descriptor_session_learns_places_the_server_checks(self):
        # A map of the default configuration that learned from images.
        self.client.get_or_create_map("descriptor-source")
        with self.client.session("descriptor-source", robot_id="py-source") as session:
            for data in self.walk_files():
                session.send(data)
        list(session.events())
        source = self.client.list_places("descriptor-source", full=True)
        self.assertTrue(source)
        # Places learned from images carry their thumbnail (a JPEG) in the
        # full view only.
        self.assertTrue(all(p.thumbnail_jpeg.startswith(b"\xff\xd8") for p in source))
        self.assertFalse(any(p.thumbnail_jpeg for p in self.client.list_places("descriptor-source")))

        # Descriptors as bench/lib/synthetic_descriptors.cc makes them: near
        # identical within a place, wild in the transitions; the coherency
        # detector cuts them at the transitions.
        config = map_pb2.MapConfig()
        config.detector.segmentation = map_pb2.SEGMENTATION_COHERENCY
        created = self.client.create_map("descriptors", config=config)
        fingerprint = self.client.descriptor_fingerprint("descriptors")
        self.assertEqual(fingerprint, created.descriptor_fingerprint)
        self.assertEqual(fingerprint, self.client.get_map("descriptor-source").descriptor_fingerprint)
        # The default layout: 600 bubble values and the 756-value gradient
        # block (core/frame_features.h, kExtendedDescriptorLength).
        length = 1356
        rng = numpy.random.default_rng(11)
        index = numpy.arange(length, dtype=numpy.float32)

        def place_descriptor(place):
            return (2.0 + 1.5 * (1.0 + numpy.sin(0.37 * index * (place + 1) + place))
                    + rng.uniform(-0.02, 0.02, length)).astype(numpy.float32)

        with self.client.session("descriptors", robot_id="py-thin-link") as session:
            for place in range(3):
                for _ in range(20):
                    session.send_descriptor(place_descriptor(place), 0.5, 0.05)
                for _ in range(6):
                    session.send_descriptor(rng.uniform(0.2, 8.0, length), 0.5, 0.05)
            # Checked by the client before anything is sent: the robot's own
            # configuration, the values' range and shape.
            with self.assertRaises(topos.Error) as other_config:
                session.send_descriptor(place_descriptor(0), 0.5, 0.05,
                                        fingerprint=fingerprint ^ 1)
            self.assertEqual(other_config.exception.code, grpc.StatusCode.FAILED_PRECONDITION)
            for values in (numpy.full(length, numpy.nan), numpy.full(length, 2e6),
                           numpy.ones((2, length)), []):
                with self.assertRaises(ValueError):
                    session.send_descriptor(values, 0.5, 0.05)
            with self.assertRaises(ValueError):
                session.send_descriptor(place_descriptor(0), 1.5, 0.05)
            # The length is the server's check: a FrameError naming the field.
            short = session.send_descriptor(place_descriptor(0)[:-1], 0.5, 0.05)
        events = list(session.events())
        errors = [e.frame_error for e in events if e.HasField("frame_error")]
        self.assertEqual([(e.sequence_number, e.field) for e in errors],
                         [(short, "frame.precomputed_descriptor.values")], errors[:1])
        self.assertIn(f"has {length - 1} values", errors[0].message)
        self.assertEqual(short, 3 * 26 + 1)  # refused values took no sequence number
        results = [e.frame_result for e in events if e.HasField("frame_result")]
        self.assertEqual(len(results), 3 * 26)
        learned = [e for e in events if e.HasField("place_learned")]
        self.assertEqual(len(learned), 3)
        places = self.client.list_places("descriptors", full=True)
        self.assertEqual(len(places), 3)
        self.assertFalse(any(p.thumbnail_jpeg for p in places))  # no image, no thumbnail

    def test_health(self):
        self.assertTrue(self.client.health())
        with topos.Client("127.0.0.1:1", timeout=1) as nowhere:
            with self.assertRaises(topos.Error) as down:
                nowhere.health()
            self.assertIn(down.exception.code,
                          (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED))


def openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def make_tls_files(directory):
    """A throw-away CA and a server certificate for localhost/127.0.0.1."""
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes",
            "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=Python Test CA",
            cwd=directory)
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes",
            "-keyout", "server.key", "-out", "server.csr", "-subj", "/CN=localhost",
            cwd=directory)
    with open(os.path.join(directory, "san.cnf"), "w") as f:
        f.write("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    openssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", "server.pem", "-days", "2", "-extfile", "san.cnf",
            cwd=directory)


def make_token(principal, role, directory):
    """A token made by topos-token, and its principal for the credentials file."""
    made = subprocess.run([os.path.join(BINARY_DIR, "bin", "topos-token"), principal],
                          check=True, capture_output=True, text=True)
    token = made.stdout.strip()
    entry = made.stderr.strip()
    path = os.path.join(directory, principal + ".token")
    with open(path, "w") as f:
        f.write(token + "\n")
    text = f'principal {{ name: "{principal}" {entry} grant {{ maps: "*" role: {role} }} }}\n'
    return token, path, text


@unittest.skipIf(shutil.which("openssl") is None, "openssl is not installed")
class SecuredServerTest(unittest.TestCase):
    """TLS and bearer tokens: tls_ca, token_file, token and $TOPOS_TOKEN."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="topos-py-tls-")
        make_tls_files(cls.dir)
        cls.admin, cls.admin_file, admin_text = make_token("admin", "ROLE_ADMIN", cls.dir)
        cls.reader, cls.reader_file, reader_text = make_token("reader", "ROLE_READ", cls.dir)
        credentials = os.path.join(cls.dir, "credentials.textproto")
        with open(credentials, "w") as f:
            f.write(admin_text + reader_text)
        cls.server = Server(["--tls-cert", os.path.join(cls.dir, "server.pem"),
                             "--tls-key", os.path.join(cls.dir, "server.key"),
                             "--credentials-file", credentials], directory=cls.dir)
        cls.target = "localhost:" + cls.server.target.rsplit(":", 1)[1]
        cls.ca = os.path.join(cls.dir, "ca.pem")

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def test_token_file_and_token_over_tls(self):
        with topos.Client(self.target, tls_ca=self.ca, token_file=self.admin_file) as admin:
            self.assertEqual(admin.create_map("secured").name, "maps/secured")
        with topos.Client(self.target, tls_ca=self.ca, token=self.reader) as reader:
            self.assertIn("maps/secured", [m.name for m in reader.list_maps()])
            with self.assertRaises(topos.Error) as denied:
                reader.delete_map("secured")
            self.assertEqual(denied.exception.code, grpc.StatusCode.PERMISSION_DENIED)
            self.assertNotIn(self.reader, denied.exception.details)

    def test_token_from_the_environment(self):
        os.environ["TOPOS_TOKEN"] = self.reader
        try:
            with topos.Client(self.target, tls_ca=self.ca) as reader:
                reader.list_maps()
        finally:
            del os.environ["TOPOS_TOKEN"]

    def test_no_token_or_a_wrong_one_is_unauthenticated(self):
        for token in (None, self.admin + "x"):
            with topos.Client(self.target, tls_ca=self.ca, token=token) as client:
                with self.assertRaises(topos.Error) as refused:
                    client.list_maps()
                self.assertEqual(refused.exception.code, grpc.StatusCode.UNAUTHENTICATED)

    def test_navigate_carries_the_token(self):
        with topos.Client(self.target, tls_ca=self.ca, token_file=self.admin_file) as admin:
            admin.get_or_create_map("secured-walk")
            with admin.session("secured-walk", robot_id="py-tls", window=4) as session:
                for frame in textured_frames(20, seed=5):
                    session.send(frame)
            results = [e for e in session.events() if e.HasField("frame_result")]
            self.assertEqual(len(results), 20)
        with topos.Client(self.target, tls_ca=self.ca, token_file=self.reader_file) as reader:
            with self.assertRaises(topos.Error) as denied:
                reader.session("secured-walk", robot_id="py-r")
            self.assertEqual(denied.exception.code, grpc.StatusCode.PERMISSION_DENIED)

    def test_bad_settings_are_value_errors(self):
        with self.assertRaises(ValueError):
            topos.Client(self.target, tls_ca=os.path.join(self.dir, "missing.pem"))
        with self.assertRaises(ValueError):
            topos.Client(self.target, tls_ca=self.ca, tls_cert=self.ca)
        with self.assertRaises(ValueError):
            topos.Client(self.target, token="a", token_file=self.admin_file)


if __name__ == "__main__":
    unittest.main(verbosity=2)
