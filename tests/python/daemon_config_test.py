"""sed_daemon --config FILE (infer/cli/include/sedmon/cli_main.h, AddConfigFile): every flag may be set in the file, the
command line wins over it, a UTF-8 byte order mark and CRLF lines are accepted, an unknown key, a
key twice or a bad value is exit 2 with the file and the key named (a type error saying the type
expected), and a file that cannot be read is exit 1 with the system's reason. The shipped /etc/sedmon/sed-daemon.conf
(tools/packaging/sed-daemon.conf) is its header and `sed_daemon --print-config --model
/var/lib/sedmon/model/model.pt`, to the byte, so that a flag added to the daemon cannot be missing
from it: SED_WRITE_CONFIG=1 rewrites it from the built daemon when this test says it differs."""
import os
import re
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sedtest  # noqa: E402

DAEMON = os.path.join(sedtest.BINARY_DIR, "bin", "sed_daemon")
SOURCE_DIR = os.environ.get("SED_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "../.."))
SHIPPED = os.path.join(SOURCE_DIR, "tools", "packaging", "sed-daemon.conf")
SHIPPED_MODEL = "/var/lib/sedmon/model/model.pt"
# Actions, not settings: on the command line only.
COMMAND_LINE_ONLY = {"--help", "--version", "--config", "--print-config", "--info"}


def daemon(*args):
    return subprocess.run([DAEMON, *map(str, args)], capture_output=True, text=True, timeout=60)


class DaemonConfigTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory(prefix="sedmon_config_")
        self.addCleanup(self.dir.cleanup)

    def config(self, text):
        path = os.path.join(self.dir.name, "sed-daemon.conf")
        with open(path, "w") as f:
            f.write(text)
        return path

    def test_shipped_config_is_print_config(self):
        p = daemon("--print-config", "--model", SHIPPED_MODEL)
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(SHIPPED) as f:
            shipped = f.read()
        # The packaging header: the comment lines up to the first empty line.
        header = shipped.split("\n\n", 1)[0] + "\n\n"
        self.assertTrue(all(line.startswith("#") for line in header.split("\n")[:-2]), header)
        if shipped != header + p.stdout:
            if os.environ.get("SED_WRITE_CONFIG") == "1":
                with open(SHIPPED, "w") as f:
                    f.write(header + p.stdout)
                self.skipTest(f"rewrote {SHIPPED}")
            self.fail(f"{SHIPPED} is not its header followed by `sed_daemon --print-config --model "
                      f"{SHIPPED_MODEL}`: a flag was added or its help changed. Rewrite it with "
                      f"SED_WRITE_CONFIG=1 SED_BINARY_DIR=build python3 {__file__} and review the diff.\n"
                      f"--print-config says:\n{p.stdout}")
        self.assertIn(f'\nmodel = "{SHIPPED_MODEL}"\n', shipped)

    def test_every_flag_of_help_may_be_set_in_the_file(self):
        help_text = daemon("--help").stdout
        flags = set(re.findall(r"^\s+(?:-\w,\s*)?(--[a-z0-9-]+)", help_text, re.M))
        self.assertIn("--listen", flags)
        printed = daemon("--print-config").stdout
        keys = set(re.findall(r"^(?:# )?([a-z0-9-]+) =", printed, re.M))
        self.assertEqual({f[2:] for f in flags - COMMAND_LINE_ONLY}, keys)

    def test_values_are_read_and_the_command_line_wins(self):
        path = self.config('# a comment\nthreads = 3\nlisten = "127.0.0.1:0"\nlateness-s = 0.25\n')
        p = daemon("--config", path, "--threads", 5, "--print-config")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("\nthreads = 5\n", p.stdout)
        self.assertIn('\nlisten = "127.0.0.1:0"\n', p.stdout)
        self.assertIn("\nlateness-s = 0.25\n", p.stdout)
        self.assertIn("\n# max-sessions = 4096\n", p.stdout)  # not set: its default, commented out

    def test_missing_model_is_exit_1_naming_it(self):
        missing = os.path.join(self.dir.name, "model", "model.pt")
        p = daemon("--config", self.config(f'model = "{missing}"\nlisten = "127.0.0.1:0"\n'))
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn(f"cannot open model {missing}", p.stderr)

    def test_bad_files_are_usage_errors_naming_file_and_key(self):
        cases = [
            ("thread = 3\n", "unknown key 'thread'"),
            ("threads 3\n", "unknown key 'threads 3'"),
            ("threads = 100\n", "key 'threads' = 100: --threads: Value 100 not in range"),
            ('idle-timeout-s = "soon"\n', "key 'idle-timeout-s'"),
            ('scorer = "gpu"\n', "key 'scorer' = \"gpu\""),
            ("threads = 2\nthreads = 3\n", "key 'threads'"),
            ('config = "other.conf"\n', "key 'config' may be given on the command line only"),
            ("info = true\n", "key 'info' may be given on the command line only"),
        ]
        for text, expected in cases:
            with self.subTest(text=text):
                path = self.config(text)
                p = daemon("--config", path, "--model", "unused.pt")
                self.assertEqual(p.returncode, 2, p.stderr)
                self.assertIn(f"sed_daemon: error: {path}: {expected}", p.stderr)

    def test_an_unreadable_file_is_exit_1_with_the_reason(self):
        absent = os.path.join(self.dir.name, "absent.conf")
        p = daemon("--config", absent)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn(f"sed_daemon: error: --config {absent}: cannot read the file: No such file or "
                      "directory", p.stderr)

    def test_a_byte_order_mark_and_crlf_lines_are_accepted(self):
        path = os.path.join(self.dir.name, "windows.conf")
        with open(path, "wb") as f:
            f.write(b'\xef\xbb\xbfmodel = "/m/model.pt"\r\nlisten = "127.0.0.1:7999"\r\nthreads = 3\r\n')
        p = daemon("--config", path, "--print-config")
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn('\nmodel = "/m/model.pt"\n', p.stdout)
        self.assertIn('\nlisten = "127.0.0.1:7999"\n', p.stdout)
        self.assertIn("\nthreads = 3\n", p.stdout)

    def test_value_errors_name_the_file_and_the_key_and_type_errors_the_type(self):
        cases = [
            ('listen = "nowhere"\n', "key 'listen' "),
            ('http = "nowhere"\n', "key 'http' "),
            ("threads = two\n", "key 'threads' = \"two\": expected an integer from 1 to 64"),
        ]
        for text, expected in cases:
            with self.subTest(text=text):
                path = self.config(text)
                p = daemon("--config", path, "--model", "unused.pt")
                self.assertEqual(p.returncode, 2, p.stderr)
                self.assertIn(f"sed_daemon: error: {path}: {expected}", p.stderr)
        # The same value on the command line is the flag's, not the file's.
        p = daemon("--config", self.config("threads = 2\n"), "--model", "unused.pt", "--listen", "nowhere")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("sed_daemon: error: --listen ", p.stderr)

    def test_a_bad_command_line_value_is_not_blamed_on_the_file(self):
        path = self.config("threads = 100\n")
        p = daemon("--config", path, "--threads", 0, "--model", "unused.pt")
        self.assertEqual(p.returncode, 2)
        self.assertNotIn(path, p.stderr)
        self.assertIn("--threads", p.stderr)


if __name__ == "__main__":
    unittest.main()
