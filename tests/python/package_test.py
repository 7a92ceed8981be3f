"""The Debian package (tools/packaging). `cpack -G DEB` on the build makes sedmon_<version>_<arch>.deb;
its files are tools/packaging/sedmon.files; its Depends are what dpkg-shlibdeps derives for the packaged
binaries (each linked library's package at the oldest version with the symbols used, never above the
version built against) plus the runtime( lines of third_party/packages.txt that no binary links, and the
linked ones equal, binary by binary, the packages owning the libraries the packaged binaries link
(readelf NEEDED, ldd, dpkg -S), so that the list cannot drift; it has a machine-readable (DEP-5)
copyright file, a changelog, a Maintainer that is not on localhost and a Description as Debian policy
wraps it; lintian finds no error in it and no warning that docs/deployment.md does not list; cpack run
from a copy of the build folder, with the original hidden (a mount namespace), makes the same package;
its unit passes systemd-analyze verify. Extracted (dpkg-deb -x) into a temporary root, the packaged
train_sed makes a small model, and the packaged sed_daemon, started as the unit starts it (--config: a
copy of the packaged config file with port 0 and that model) with NOTIFY_SOCKET on a socket of this
test, says READY=1 (no log is read), serves a replay from the packaged sed_replay, says RELOADING=1
then READY=1 on SIGHUP and STOPPING=1 on SIGTERM, and exits 0. The binaries run against this
machine's LibTorch and the rest, as they would on the box that installs the package."""
import difflib
import gzip
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sedtest  # noqa: E402

SOURCE_DIR = os.environ.get("SED_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "../.."))
PACKAGING = os.path.join(SOURCE_DIR, "tools", "packaging")
BINARIES = ["sed_daemon", "train_sed", "sed_replay", "sed_stream", "sed_bench"]
RUNTIME_LINE = re.compile(r"^([a-z0-9][^\s]*)\s+(\S+)\s+runtime\(([^)]*)\)")


def output(*args, **kwargs):
    return subprocess.run(list(map(str, args)), check=True, capture_output=True, text=True, **kwargs).stdout


def runtime_packages():
    """{package: (version, [what needs it: binaries, "loaded", "scripts"])} from packages.txt."""
    out = {}
    with open(os.path.join(SOURCE_DIR, "third_party", "packages.txt")) as f:
        for line in f:
            m = RUNTIME_LINE.match(line)
            if m:
                out[m.group(1)] = (m.group(2), [w.strip() for w in m.group(3).split(",")])
    return out


def owning_packages(paths):
    """{path: the package that ships it}, by one `dpkg -S` (seconds each), trying each path's other
    spellings under merged /usr (/lib/x is /usr/lib/x) and its real path."""
    spellings = {}
    for path in paths:
        forms = []
        for p in (path, os.path.realpath(path)):
            forms += [p, p[4:] if p.startswith("/usr/") else "/usr" + p]
        spellings[path] = forms
    found = {}
    listing = subprocess.run(["dpkg", "-S", *sorted({f for forms in spellings.values() for f in forms})],
                             capture_output=True, text=True).stdout
    for line in listing.splitlines():
        packages, _, shipped = line.partition(": ")
        found.setdefault(shipped.strip(), packages.split(",")[0].split(":")[0].strip())
    out = {}
    for path, forms in spellings.items():
        owner = next((found[f] for f in forms if f in found), None)
        assert owner, f"no package ships {path} (dpkg -S)"
        out[path] = owner
    return out


def linked_packages(binary):
    """The packages owning the libraries binary links directly (its NEEDED entries)."""
    needed = re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", output("readelf", "-d", "-W", binary))
    resolved = dict(re.findall(r"^\s*(\S+) => (/\S+)", output("ldd", binary), re.M))
    missing = [n for n in needed if n not in resolved and not n.startswith("ld-linux")]
    assert not missing, f"{binary}: ldd does not resolve {missing}"
    return set(owning_packages([resolved[n] for n in needed if n in resolved]).values())


class PackageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_deb_")
        out = os.path.join(cls.dir, "out")
        # -B: the package and CPack's staging go to the temporary folder, not into the build.
        p = subprocess.run(["cpack", "-G", "DEB", "-B", out, "--config",
                            os.path.join(sedtest.BINARY_DIR, "CPackConfig.cmake")],
                           cwd=sedtest.BINARY_DIR, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"cpack failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
        debs = [f for f in os.listdir(out) if f.endswith(".deb")]
        assert len(debs) == 1, debs
        cls.deb_name = debs[0]
        cls.deb = os.path.join(out, debs[0])
        cls.root = os.path.join(cls.dir, "root")
        output("dpkg-deb", "-x", cls.deb, cls.root)
        cls.control = os.path.join(cls.dir, "control")
        output("dpkg-deb", "-e", cls.deb, cls.control)
        cls.bin = os.path.join(cls.root, "usr", "bin")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, True)

    def test_file_name_and_fields(self):
        version = output(os.path.join(self.bin, "sed_daemon"), "--version").split()[1]
        arch = output("dpkg", "--print-architecture").strip()
        self.assertEqual(self.deb_name, f"sedmon_{version}_{arch}.deb")
        fields = dict(re.findall(r"^(\S+): (.*)$", output("dpkg-deb", "-f", self.deb), re.M))
        self.assertEqual(fields["Package"], "sedmon")
        self.assertEqual(fields["Version"], version)
        self.assertEqual(fields["Architecture"], arch)
        self.assertEqual(fields["Section"], "science")
        self.assertRegex(fields["Maintainer"], r"^[^<>]+ <[^@<>\s]+@[^@<>\s]+\.[a-z]+>$")
        self.assertNotIn("localhost", fields["Maintainer"])
        depends = {}
        for d in fields["Depends"].split(", "):
            m = re.fullmatch(r"([a-z0-9][a-z0-9+.-]+)(?: \(>= ([^)]+)\))?", d)
            self.assertTrue(m, d)
            depends[m.group(1)] = m.group(2)
        binaries = set(BINARIES)
        for name, (version, users) in runtime_packages().items():
            with self.subTest(package=name):
                self.assertIn(name, depends)
                if binaries.isdisjoint(users):  # not linked: as third_party/packages.txt says
                    self.assertEqual(depends[name], version)
                elif depends[name] is not None:  # linked: dpkg-shlibdeps's, at most what was built against
                    installed = output("dpkg-query", "-W", "-f", "${Version}", name)
                    self.assertEqual(subprocess.run(["dpkg", "--compare-versions", depends[name], "le",
                                                     installed]).returncode, 0, (depends[name], installed))
        self.assertEqual(sorted(depends), sorted(runtime_packages()), "Depends beyond the runtime( lines")
        self.assertFalse([d for d in depends if d.endswith("-dev")], "a build package in Depends")

    def test_description_as_debian_policy_wraps_it(self):
        control = output("dpkg-deb", "-f", self.deb, "Description").rstrip("\n").split("\n")
        summary, long_lines = control[0], control[1:]
        self.assertLessEqual(len(summary), 80)
        self.assertTrue(long_lines)
        for line in long_lines:
            self.assertRegex(line, r"^ \S", "a long-description line starts with exactly one space")
            self.assertLessEqual(len(line), 80, line)

    def test_copyright_and_changelog(self):
        doc = os.path.join(self.root, "usr", "share", "doc", "sedmon")
        with open(os.path.join(doc, "copyright")) as f:
            text = f.read()
        self.assertTrue(text.startswith("Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/\n"))
        paragraphs = [p for p in text.split("\n\n") if p.strip()]
        self.assertIn("Upstream-Name: sedmon", paragraphs[0])
        files = [p for p in paragraphs if p.startswith("Files: ")]
        self.assertTrue(files)
        for p in files:
            self.assertRegex(p, r"(?m)^Copyright: \S")
            self.assertRegex(p, r"(?m)^License: \S")
        version = output(os.path.join(self.bin, "sed_daemon"), "--version").split()[1]
        with gzip.open(os.path.join(doc, "changelog.gz"), "rt") as f:
            self.assertTrue(f.readline().startswith(f"sedmon ({version}) "))

    def test_lintian_finds_no_error_and_only_the_documented_warnings(self):
        if not shutil.which("lintian"):
            self.fail("lintian is not installed (third_party/packages.txt; bash tools/setup.sh installs it)")
        p = subprocess.run(["lintian", "--tag-display-limit", "0", self.deb], capture_output=True, text=True,
                           timeout=600)
        tags = [line for line in p.stdout.splitlines() if re.match(r"^[EWIPX]: ", line)]
        errors = [t for t in tags if t.startswith("E: ")]
        self.assertEqual(errors, [], p.stdout + p.stderr)
        with open(os.path.join(SOURCE_DIR, "docs", "deployment.md")) as f:
            documented = set(re.findall(r"`W: sedmon: ([a-z0-9-]+)", f.read()))
        warned = {t.split()[2] for t in tags if t.startswith("W: ")}
        self.assertEqual(warned - documented, set(),
                         "lintian warnings that docs/deployment.md (\"What lintian says\") does not list:\n" + p.stdout)

    def test_cpack_from_a_copy_of_the_build_folder(self):
        if subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode != 0:
            self.skipTest("no mount namespace here (unshare -m needs root) to hide the original build folder")
        copy = os.path.join(self.dir, "build_copy")
        subprocess.run(["cp", "-a", sedtest.BINARY_DIR, copy], check=True)
        out = os.path.join(self.dir, "copy_out")
        original = os.path.realpath(sedtest.BINARY_DIR)
        # The original folder is an empty tmpfs for cpack: a path into it finds nothing.
        script = 'mount -t tmpfs none "$1" && cd "$2" && cpack -G DEB -B "$3" --config "$2/CPackConfig.cmake"'
        p = subprocess.run(["unshare", "-m", "sh", "-c", script, "sh", original, copy, out], capture_output=True,
                           text=True, timeout=600)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)

        def listing(deb):
            return sorted(" ".join(line.split()[:3] + line.split()[5:]) for line in
                          output("dpkg-deb", "-c", deb).splitlines())
        self.assertEqual(listing(os.path.join(out, self.deb_name)), listing(self.deb))
        self.assertEqual(output("dpkg-deb", "-f", os.path.join(out, self.deb_name)), output("dpkg-deb", "-f", self.deb))

    def test_file_list(self):
        # "mode owner path" a line, from `dpkg-deb -c`: "-rwxr-xr-x root/root 123 date time ./usr/bin/x".
        files = []
        for line in output("dpkg-deb", "-c", self.deb).splitlines():
            mode, owner, _, _, _, path = line.split(None, 5)
            path = path.split(" -> ")[0][1:]
            if path != "/":
                files.append(f"{mode} {owner} {path}")
        files.sort(key=lambda f: f.split()[2])
        with open(os.path.join(PACKAGING, "sedmon.files")) as f:
            expected = sorted((line.strip() for line in f if line.strip() and not line.startswith("#")),
                              key=lambda f: f.split()[2])
        diff = "\n".join(difflib.unified_diff(expected, files, "tools/packaging/sedmon.files", self.deb_name,
                                              lineterm=""))
        if expected != files:
            self.fail("the package's files differ from the expected list:\n" + diff)

    def test_control_files(self):
        with open(os.path.join(self.control, "conffiles")) as f:
            self.assertEqual(f.read().split(), ["/etc/sedmon/sed-daemon.conf"])
        for script in ("postinst", "prerm", "postrm"):
            path = os.path.join(self.control, script)
            self.assertTrue(os.access(path, os.X_OK), script)
            subprocess.run(["sh", "-n", path], check=True)
        with open(os.path.join(self.root, "etc", "sedmon", "sed-daemon.conf")) as f, \
                open(os.path.join(PACKAGING, "sed-daemon.conf")) as g:
            self.assertEqual(f.read(), g.read())

    def test_depends_are_what_the_binaries_link(self):
        declared = runtime_packages()
        for binary in BINARIES:
            with self.subTest(binary=binary):
                linked = linked_packages(os.path.join(self.bin, binary))
                listed = {name for name, (_, users) in declared.items() if binary in users}
                self.assertEqual(linked, listed,
                                 f"{binary} links libraries of {sorted(linked)}; third_party/packages.txt lists "
                                 f"runtime({binary}) for {sorted(listed)}")
        # "loaded": LibTorch loads it through an alternative (libblas.so.3), so no NEEDED names it.
        ldd = output("ldd", os.path.join(self.bin, "sed_daemon"))
        loaded = set(owning_packages(re.findall(r"=> (/\S+)", ldd)).values())
        blas = ["%s => %s" % (n, os.path.realpath(p))
                for n, p in re.findall(r"^\s*(lib(?:blas|lapack)\.so\S*)\s+=>\s+(\S+)", ldd, re.M)]
        for name, (_, users) in declared.items():
            if "loaded" in users:
                # Not assertIn: the set of every package ldd names would bury the line that matters.
                self.assertTrue(name in loaded,
                                f"{name} is runtime(loaded) but sed_daemon does not load it; ldd: {blas}. "
                                "The libblas.so.3 alternative decides (update-alternatives --display "
                                "libblas.so.3-$(gcc -print-multiarch)); tools/setup.sh sets it to OpenBLAS's "
                                "OpenMP build unless it was set by hand")
        # "scripts": what the maintainer scripts run.
        scripts = ""
        for name in ("postinst", "prerm", "postrm"):
            with open(os.path.join(self.control, name)) as f:
                scripts += f.read()
        for command in ("adduser", "deb-systemd-helper", "deb-systemd-invoke"):
            self.assertIn(command, scripts)
            package = owning_packages([shutil.which(command)])[shutil.which(command)]
            self.assertIn("scripts", declared.get(package, (None, []))[1], f"{command} is in {package}")
        # "unit": the commands of the unit that the package does not ship (/bin/kill).
        with open(os.path.join(self.root, "usr", "lib", "systemd", "system", "sed-daemon.service")) as f:
            commands = set(re.findall(r"^Exec\w+=[-@:+!]*(/\S+)", f.read(), re.M)) - {"/usr/bin/sed_daemon"}
        self.assertEqual(commands, {"/bin/kill"})
        for command, package in owning_packages(commands).items():
            self.assertIn("unit", declared.get(package, (None, []))[1], f"{command} is in {package}")

    def test_python_client(self):
        # The Python client (component python) is importable from the package, and its run-time
        # packages are declared as runtime(python): both or neither.
        dist = os.path.join(self.root, "usr", "lib", "python3", "dist-packages")
        declared = [name for name, (_, users) in runtime_packages().items() if "python" in users]
        if not os.path.isdir(os.path.join(dist, "sedmon")):
            self.assertEqual(declared, [], "runtime(python) packages but no Python package in the .deb")
            self.skipTest("no Python package in this build")
        self.assertIn("python3-protobuf", declared)
        subprocess.run([sys.executable, "-c", "import sedmon"], check=True, cwd=self.dir,
                       env=dict(os.environ, PYTHONPATH=dist))

    def test_no_build_tree_rpath(self):
        for binary in BINARIES:
            dynamic = output("readelf", "-d", "-W", os.path.join(self.bin, binary))
            self.assertNotRegex(dynamic, r"\((RPATH|RUNPATH)\)", binary)

    def test_unit_verifies(self):
        if not shutil.which("systemd-analyze"):
            self.skipTest("no systemd-analyze")
        unit = os.path.join(self.root, "usr", "lib", "systemd", "system", "sed-daemon.service")
        with open(unit) as f:
            text = f.read()
        self.assertIn("\nType=notify\n", text)
        self.assertIn("\nExecStart=/usr/bin/sed_daemon --config /etc/sedmon/sed-daemon.conf\n", text)
        # verify checks that ExecStart's binary exists: a copy of the unit names the packaged one.
        # (--root=<the package> would need the rest of a system there: sysinit.target, /bin/kill.)
        copy = os.path.join(self.dir, "sed-daemon.service")
        with open(copy, "w") as f:
            f.write(text.replace("ExecStart=/usr/bin/sed_daemon", f"ExecStart={self.bin}/sed_daemon"))
        p = subprocess.run(["systemd-analyze", "verify", copy], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertEqual(p.stdout + p.stderr, "")

    def test_packaged_daemon_serves_reloads_and_stops(self):
        work = os.path.join(self.dir, "run")
        os.makedirs(work)
        corpus, model = os.path.join(work, "corpus"), os.path.join(work, "lr.pt")
        train_sed = os.path.join(self.bin, "train_sed")
        output(train_sed, "corpus", "synth", "--out", corpus, "--interactions", 4, "--seed", 3,
               "--duration-scale", 0.1)
        output(train_sed, "fit", "--corpus", corpus, "--model", "lr", "--tau", 1, "--eta", 0, "--threads", 1,
               "--out", model)
        with open(os.path.join(self.root, "etc", "sedmon", "sed-daemon.conf")) as f:
            shipped = f.read()
        config = shipped.replace('\nmodel = "/var/lib/sedmon/model/model.pt"\n', f'\nmodel = "{model}"\n')
        config = config.replace('\n# listen = "127.0.0.1:7450"\n', '\nlisten = "127.0.0.1:0"\n')
        self.assertEqual(config.count(model) + config.count('listen = "127.0.0.1:0"'), 2, config)
        config_path = os.path.join(work, "sed-daemon.conf")
        with open(config_path, "w") as f:
            f.write(config)

        notify_path = os.path.join(work, "notify.sock")
        notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        notify.bind(notify_path)
        notify.settimeout(60)
        self.addCleanup(notify.close)

        def receive():
            return dict(line.split("=", 1) for line in notify.recv(4096).decode().splitlines())

        log = open(os.path.join(work, "daemon.log"), "w+")
        self.addCleanup(log.close)
        daemon = subprocess.Popen([os.path.join(self.bin, "sed_daemon"), "--config", config_path], stderr=log,
                                  env=dict(os.environ, NOTIFY_SOCKET=notify_path))
        try:
            ready = receive()
            self.assertEqual(ready.get("READY"), "1", ready)
            m = re.fullmatch(r"serving (lr-tau1-eta0\S*) on 127\.0\.0\.1:(\d+)", ready["STATUS"])
            self.assertTrue(m, ready["STATUS"])
            replay = subprocess.run([os.path.join(self.bin, "sed_replay"), "--corpus", corpus, "--interaction",
                                     "u0001", "--speed", "max", "--connect", f"127.0.0.1:{m.group(2)}", "--quiet"],
                                    capture_output=True, text=True, timeout=120)
            self.assertEqual(replay.returncode, 0, replay.stdout + replay.stderr)
            decisions = int(re.search(r"summary: (\d+) decisions, 0 errors", replay.stdout).group(1))
            self.assertGreater(decisions, 0)
            daemon.send_signal(signal.SIGHUP)
            self.assertEqual(receive(), {"RELOADING": "1"})
            self.assertEqual(receive().get("READY"), "1")
            daemon.send_signal(signal.SIGTERM)
            self.assertEqual(receive(), {"STOPPING": "1"})
            self.assertEqual(daemon.wait(timeout=20), 0)
        finally:
            if daemon.poll() is None:
                daemon.kill()
                daemon.wait()
        log.seek(0)
        self.assertIn(f"path={model}", log.read())  # the model of the config file, not a default

    def test_shipped_config_without_its_model_is_exit_1(self):
        shipped_model = "/var/lib/sedmon/model/model.pt"
        if os.path.exists(shipped_model):
            self.skipTest(f"{shipped_model} exists on this machine")
        p = subprocess.run([os.path.join(self.bin, "sed_daemon"), "--config",
                            os.path.join(self.root, "etc", "sedmon", "sed-daemon.conf")],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn(f"cannot open model {shipped_model}", p.stderr)


if __name__ == "__main__":
    unittest.main()
