"""`aero.ray` on a real two-node Ray cluster on this machine, bound to loopback only.

One cluster (a head and a second node, one CPU each) serves the module. Ray resolves
"127.0.0.1" in an address to the machine's interface address (and `--node-ip-address` alone
does not stop the driver from doing so); with RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 every Ray
process (driver, node managers, workers, agents) takes the loopback address as its own, and
each node is also given node_ip_address=127.0.0.1. The nodes inherit this process's
environment, which is how they find the `aero` package under test (as an installed package
would be found on a real node). Skipped without Ray, except under AERO_TEST_ALL=1.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import aero
import aero.ray

from conftest import HERE, requires

# Read by Ray when it is imported, so set before that (see the module documentation).
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"

if os.environ.get("AERO_TEST_ALL") == "1":
    import ray  # noqa: F401 — under AERO_TEST_ALL=1 a missing Ray is a failure
else:
    ray = pytest.importorskip(
        "ray", reason="Ray is not installed (make venv-ray); AERO_TEST_ALL=1 makes this a failure"
    )

from ray.cluster_utils import Cluster  # noqa: E402

pytestmark = requires("aero_search_new")

LOOPBACK = "127.0.0.1"
TUNNEL = dict(particles=4096, bursts=2)
#: Evaluations of a quarter of a second, so that every node gets work and is busy when it goes.
SLOW = dict(particles=1 << 20, bursts=2, threads=1)
GRID = dict(grid_x=4, grid_y=2)
#: Evaluations of one CMA-ES generation on a 4 x 2 grid: the original and 10 candidates.
GENERATION = 11
#: Longest wait for any one batch of tasks, s.
BATCH_TIMEOUT = 120.0
PACKAGE = os.path.dirname(HERE)


def node_env():
    """The environment the nodes and any second driver start with."""
    env = dict(os.environ)
    env["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    env["PYTHONPATH"] = os.pathsep.join(p for p in (PACKAGE, env.get("PYTHONPATH")) if p)
    # Keep Ray's own start-up work small: no usage report, no dashboard, quiet logs.
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    return env


class Deadline:
    """Raises TimeoutError in the main thread after `seconds` (Ray's start-up and connection
    calls have no timeout of their own)."""

    def __init__(self, seconds, what):
        self.seconds, self.what = seconds, what

    def _fire(self, *_):
        raise TimeoutError(f"{self.what} took over {self.seconds} s")

    def __enter__(self):
        self.previous = signal.signal(signal.SIGALRM, self._fire)
        signal.alarm(self.seconds)

    def __exit__(self, *exc):
        signal.alarm(0)
        signal.signal(signal.SIGALRM, self.previous)


@pytest.fixture(scope="module")
def cluster():
    saved = dict(os.environ)
    os.environ.update(node_env())
    c = Cluster(initialize_head=False)
    try:
        with Deadline(120, "starting the two-node cluster and connecting to it"):
            head = c.add_node(num_cpus=1, node_ip_address=LOOPBACK, include_dashboard=False)
            worker = c.add_node(num_cpus=1, node_ip_address=LOOPBACK)
            c.wait_for_nodes(timeout=60)
            ray.init(address=head.gcs_address, _node_ip_address=LOOPBACK, log_to_driver=False)
        nodes = [n for n in ray.nodes() if n["Alive"]]
        assert len(nodes) == 2, nodes
        # Nothing is sent before every node reports the loopback address.
        assert {n["NodeManagerAddress"] for n in nodes} == {LOOPBACK}, nodes
        yield {"cluster": c, "head": head, "worker": worker, "address": head.gcs_address}
    finally:
        ray.shutdown()
        c.shutdown()
        os.environ.clear()
        os.environ.update(saved)


def interface_address():
    """This machine's address towards the outside (no packet is sent), or None."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))
        except OSError:
            return None
        addr = s.getsockname()[0]
    return None if addr.startswith("127.") else addr


def designs_of(model, count, seed):
    rng = np.random.default_rng(seed)
    base = model.heights()
    return [
        np.maximum(base + rng.normal(0, 0.08, base.shape), 0).astype(np.float32)
        for _ in range(count)
    ]


def test_every_part_of_the_cluster_is_on_loopback(cluster):
    @ray.remote(num_cpus=1)
    def where():
        return ray.util.get_node_ip_address()

    assert set(ray.get([where.remote() for _ in range(4)], timeout=60)) == {LOOPBACK}
    assert ray._private.services.get_node_ip_address() == LOOPBACK  # the driver
    outside = interface_address()
    if outside is None:
        return
    # The GCS, node managers and object managers answer on loopback, not on the interface.
    ports = [int(cluster["address"].rsplit(":", 1)[1])]
    for n in ray.nodes():
        ports += [n["NodeManagerPort"], n["ObjectManagerPort"]]
    for port in ports:
        with socket.create_connection((LOOPBACK, port), timeout=5):
            pass
        with pytest.raises(OSError):
            socket.create_connection((outside, port), timeout=5).close()


def test_evaluate_many_on_the_cluster_equals_local_tunnels(f1, cluster):
    designs = designs_of(f1, 16, seed=1)
    log = Log()
    # Tasks of half a second: Ray's scheduler keeps a burst of very short tasks on the first
    # worker it leased, and this test is to see both nodes work.
    got = aero.ray.evaluate_many(
        f1, designs, address=cluster["address"], chunk_size=2, progress=log,
        timeout=BATCH_TIMEOUT, yaw_deg=4.0, **SLOW,
    )
    assert len(got) == 16
    for design, m in zip(designs, got):
        with aero.Tunnel(f1, yaw_deg=4.0, **SLOW) as t:
            t.set_heights(design)
            assert t.run() == m  # every field, bit for bit
    assert "8/8 tasks" in log.text
    assert "2 nodes in use" in log.text, log.text


def test_a_search_on_the_cluster_equals_the_in_process_ask_tell_run(f1, cluster):
    kwargs = dict(objective="ke+df+vcc", evaluations=2 * GENERATION, seed=3, env=GRID, **TUNNEL)
    local = aero.ray.search(f1, **kwargs)
    remote = aero.ray.search(
        f1, address=cluster["address"], chunk_size=2, timeout=BATCH_TIMEOUT, **kwargs
    )
    assert remote.generations == local.generations == 2
    assert remote.evaluations == local.evaluations == 2 * GENERATION
    np.testing.assert_array_equal(remote.best_heights, local.best_heights)
    assert remote.best_score == local.best_score
    assert remote.improvement_pct == local.improvement_pct


def command(address, checkpoint, evaluations):
    return [
        sys.executable, "-m", "aero.ray", "search", "--car", "f1", "--nx", "32",
        "--grid", "4x2", "--evaluations", str(evaluations), "--seed", "8",
        "--set", "particles=4096", "--set", "bursts=2", "--chunk-size", "1",
        "--timeout", str(BATCH_TIMEOUT), "--checkpoint", str(checkpoint), "--address", address,
    ]


def test_a_killed_driver_resumes_from_its_checkpoint(cluster, scratch):
    evaluations = 4 * GENERATION
    checkpoint = scratch / "f1.search"
    cmd = command(cluster["address"], checkpoint, evaluations)
    first = subprocess.Popen(
        cmd, env=node_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 180
        seen = []
        for line in first.stderr:
            seen.append(line)
            if line.startswith(f"search: {GENERATION}/{evaluations} evaluations"):
                break  # generation 1 is measured and checkpointed
            assert time.monotonic() < deadline, "".join(seen)
        else:
            pytest.fail("the driver ended before its first generation:\n" + "".join(seen))
        first.send_signal(signal.SIGKILL)
    finally:
        first.kill()
        first.wait(timeout=30)
    assert first.returncode == -signal.SIGKILL
    assert checkpoint.is_file()
    second = subprocess.run(
        cmd, env=node_env(), capture_output=True, text=True, timeout=300
    )
    assert second.returncode == 0, second.stderr
    assert "resumed from" in second.stderr and "after 0 generations" not in second.stderr
    resumed = json.loads(second.stdout)
    with aero.Model.preset("f1", 32) as car:
        whole = aero.ray.search(
            car, objective="ke+df+vcc", evaluations=evaluations, seed=8, env=GRID, **TUNNEL
        )
    assert resumed["evaluations"] == whole.evaluations
    assert resumed["generations"] == whole.generations == 4
    assert resumed["best_score"] == whole.best_score


#: `aero reproduce` settings small enough for the 17 cells to take a few seconds in all.
TINY_CONFIG = (
    "[env]\ngrid_x = 4\ngrid_y = 2\ntime_horizon = 4\n"
    "[tunnel]\nparticles = 1500\nbursts = 1\n"
    "[heldout]\nseeds = 3\nbursts = 1\n"
    "[ppo]\nenvs = 2\n"
)
TINY_FLAGS = ["--steps", "12", "--nx", "32", "--no-lattice-check"]
TABLES = [f"table_{t}.{e}" for t in ("drag", "ke", "vcc") for e in ("md", "csv")]


def without_seconds(value):
    """results.json's rows without their wall times."""
    if isinstance(value, dict):
        return {k: without_seconds(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [without_seconds(v) for v in value]
    return value


@pytest.fixture(scope="module")
def reproduced_locally(tmp_path_factory):
    """`aero reproduce` with the tiny settings, run by the command line in this process."""
    from aero.__main__ import cli_path

    root = tmp_path_factory.mktemp("reproduce")
    config = root / "tiny.toml"
    config.write_text(TINY_CONFIG)
    out = root / "local"
    done = subprocess.run(
        [cli_path(), "reproduce", "--out", str(out), "--config", str(config), *TINY_FLAGS],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return config, out


def test_reproduce_on_the_cluster_writes_what_aero_reproduce_writes(cluster, reproduced_locally,
                                                                    scratch):
    config, local = reproduced_locally
    out = scratch / "ray"
    log = Log()
    rows = aero.ray.reproduce(
        out, quick=False, steps=12, nx=32, config=config, lattice_check=False,
        address=cluster["address"], progress=log, timeout=BATCH_TIMEOUT,
    )
    expected = json.loads((local / "results.json").read_text())
    assert len(rows) == 17
    assert without_seconds(rows) == without_seconds(expected)
    for name in TABLES:
        assert (out / name).read_bytes() == (local / name).read_bytes(), name
    for car in ("f1", "duesen-bayern", "corvette-c8"):
        assert (out / f"curves_{car}.png").stat().st_size > 0
    # The folders came back from the nodes: policies, design files and transfer reports.
    assert (out / "runs" / "f1_ke-df-vcc_ppo" / "policy.onnx").stat().st_size > 0
    assert (out / "runs" / "corvette-c8_ke-df-vcc_random" / "best_heights.png").is_file()
    assert (out / "runs" / "duesen-bayern_ke-df-vcc_ppo-transfer" / "report.json").is_file()
    assert "Total wall time" in (out / "summary.md").read_text()
    assert "reproduce: 17/17 tasks" in log.text, log.text
    assert "2 nodes in use" in log.text, log.text


def test_python_m_aero_ray_reproduce_runs_on_the_cluster(cluster, reproduced_locally, scratch):
    config, local = reproduced_locally
    out = scratch / "cli"
    done = subprocess.run(
        [sys.executable, "-m", "aero.ray", "reproduce", "--out", str(out), "--config",
         str(config), *TINY_FLAGS, "--timeout", str(BATCH_TIMEOUT),
         "--address", cluster["address"]],
        env=node_env(), capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "reproduce: 17/17 tasks" in done.stderr and "node" in done.stderr, done.stderr
    printed = json.loads(done.stdout)
    expected = json.loads((local / "results.json").read_text())
    assert [(r["car"], r["method"]) for r in printed] == [
        (r["car"], r["method"]) for r in expected
    ]
    for name in TABLES:
        assert (out / name).read_bytes() == (local / name).read_bytes(), name


def test_reproduce_refuses_the_lattice_cross_check_and_bad_settings(cluster, scratch):
    with pytest.raises(aero.UnsupportedError, match="cross-check"):
        aero.ray.reproduce(scratch / "x", solver="lattice", address=cluster["address"])
    # Checked by the driver's command line before any task is sent.
    with pytest.raises(aero.InvalidArgumentError, match="--steps"):
        aero.ray.reproduce(scratch / "y", steps=0, address=cluster["address"])


class Log:
    """A progress stream that keeps the text and calls `action` (in the writing thread) the
    first time `mark` appears."""

    def __init__(self, mark=None, action=None):
        self.text = ""
        self.mark = mark
        self.action = action
        self.fired = False

    def write(self, s):
        self.text += s
        if self.mark and not self.fired and self.mark in self.text:
            self.fired = True
            self.action()
        return len(s)

    def flush(self):
        pass



def test_a_search_survives_losing_a_node_midway(f1, cluster):
    # Last in the module: the second node is gone afterwards.
    kwargs = dict(objective="ke+df+vcc", evaluations=3 * GENERATION, seed=9, env=GRID, **SLOW)
    local = aero.ray.search(f1, **kwargs)

    def remove_worker_node():
        # Called by the driver while generation 2 has 8 of its 11 tasks still to come.
        cluster["cluster"].remove_node(cluster["worker"], allow_graceful=False)

    log = Log(mark="search generation 2: 3/", action=remove_worker_node)
    remote = aero.ray.search(
        f1, address=cluster["address"], chunk_size=1, progress=log, timeout=BATCH_TIMEOUT,
        **kwargs,
    )
    assert log.fired, log.text
    # Its processes are gone (the GCS marks it dead only after its health-check timeout).
    assert not cluster["worker"].any_processes_alive()
    generation_1 = log.text.split("search generation 2")[0]
    assert "2 nodes in use" in generation_1, "the second node took no work before it went"
    # Tasks lost with the node ran again on the head: the same result, nothing missing.
    assert remote.evaluations == local.evaluations == 3 * GENERATION
    assert remote.generations == 3
    np.testing.assert_array_equal(remote.best_heights, local.best_heights)
    assert remote.best_score == local.best_score
    assert "1 node in use" in log.text.split("search generation 3")[-1]
