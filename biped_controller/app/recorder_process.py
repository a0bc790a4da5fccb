"""The recorder node in a process of its own, driven over its stdin/stdout (used by ``biped demo``).

Why a process: rclpy's EventsExecutor (the demo's) takes no raw subscriptions, so an in-process
recorder needs a thread of its own, and under the GIL its callbacks slowed the 1 kHz walk to a
quarter of real time. In a child process the recorder runs on the other core.

Protocol: one JSON object per line. The child writes ``{"ready": true, "bag": DIR}`` once its
node is up; then answers each request line of the parent:
  ``{"cmd": "status"}`` -> ``{"topics": [recorded topics], "counts": {topic: messages}}``
  ``{"cmd": "stop"}``   -> finishes the bag -> ``{"closed": true, "counts": {...}, "bag": DIR}``
If the node cannot start (the bag folder exists, a bad parameter) the first line is
``{"error": why}`` and the child exits with 2.
End of stdin (the parent died) stops it as ``stop`` does; so does the first SIGINT or SIGTERM
(later ones are ignored while the bag is being finished). Logging goes to stderr.
"""
from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from typing import Dict, Iterable, List, Optional


# ----------------------------------------------------------------------------- child
def _child(argv: Optional[List[str]] = None) -> int:
    import argparse

    from rclpy.parameter import Parameter

    from biped_controller.nodes.recorder_node import RecorderNode
    from biped_planner.ros.runtime import ros_context, spin_node_until

    ap = argparse.ArgumentParser(prog="recorder_process")
    ap.add_argument("--output", required=True, help="the bag folder")
    ap.add_argument("--compression", default="zstd")
    ap.add_argument("--discovery-period", type=float, default=0.05, metavar="S")
    a = ap.parse_args(argv)

    def say(obj) -> None:
        try:
            sys.stdout.write(json.dumps(obj) + "\n")
            sys.stdout.flush()
        except (BrokenPipeError, ValueError):      # the parent is gone: nobody to tell
            pass

    # our own SIGINT/SIGTERM handling: the first one finishes the bag, later ones (a terminal's
    # Ctrl-C reaches the demo and this child; the demo then asks again) must not interrupt that
    with ros_context(signals=False) as context:
        try:
            node = RecorderNode(context=context, parameter_overrides=[
                Parameter("output", value=a.output), Parameter("compression", value=a.compression),
                Parameter("discovery_period_s", value=float(a.discovery_period))])
        except (OSError, ValueError) as exc:              # bad output or parameters: say why
            say({"error": str(exc)})
            return 2
        requests: "queue.Queue[dict]" = queue.Queue()

        def read_stdin():
            for line in sys.stdin:
                line = line.strip()
                if line:
                    try:
                        requests.put(json.loads(line))
                    except ValueError:
                        say({"error": f"not JSON: {line[:80]}"})
            requests.put({"cmd": "stop"})                    # the parent went away

        threading.Thread(target=read_stdin, name="requests", daemon=True).start()
        stopped = threading.Event()

        def serve():
            while not requests.empty():
                cmd = requests.get().get("cmd")
                if cmd == "status":
                    say({"topics": node.recorded_topics, "counts": node.message_counts()})
                elif cmd == "stop":
                    stopped.set()
                    return
                else:
                    say({"error": f"unknown cmd {cmd!r}"})

        def on_signal(signum, _frame):
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, signal.SIG_IGN)
            stopped.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, on_signal)
        node.create_timer(0.02, serve)           # also wakes the executor for the signal handler
        say({"ready": True, "bag": str(node.bag_dir)})
        spin_node_until(node, stopped.is_set)          # destroy_node finishes the bag
        say({"closed": True, "counts": node.message_counts(), "bag": str(node.bag_dir)})
        return 0


# ----------------------------------------------------------------------------- parent
class RecorderProcess:
    """A recorder child process, driven over its stdin/stdout (the protocol above)."""

    def __init__(self, output: str, compression: str = "zstd", env: Optional[dict] = None):
        """Start the child recording to the bag folder ``output``; ``env``: its environment
        (default: ours; the ROS domain is ``env["ROS_DOMAIN_ID"]``)."""
        self.process = subprocess.Popen(
            [sys.executable, "-m", "biped_controller.app.recorder_process", "--output", str(output),
             "--compression", compression],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1, env=env)
        self._lines: "queue.Queue[Optional[str]]" = queue.Queue()
        threading.Thread(target=self._read, name="recorder-replies", daemon=True).start()
        self.bag_dir: Optional[str] = None

    def _read(self) -> None:
        for line in self.process.stdout:
            self._lines.put(line)
        self._lines.put(None)

    def _reply(self, timeout_s: float) -> dict:
        try:
            line = self._lines.get(timeout=timeout_s)
        except queue.Empty:
            raise TimeoutError(f"recorder process: no answer in {timeout_s:g} s") from None
        if line is None:
            raise RuntimeError(f"recorder process exited (code {self.process.wait()})")
        return json.loads(line)

    def _request(self, cmd: str, timeout_s: float = 10.0) -> dict:
        self.process.stdin.write(json.dumps({"cmd": cmd}) + "\n")
        self.process.stdin.flush()
        return self._reply(timeout_s)

    def wait_ready(self, timeout_s: float = 60.0) -> str:
        """Wait for the child's node; returns the bag folder (ValueError: why it did not start)."""
        reply = self._reply(timeout_s)
        if "error" in reply:
            self.process.wait(timeout=10)
            raise ValueError(f"recorder: {reply['error']}")
        self.bag_dir = reply["bag"]
        return self.bag_dir

    def status(self) -> dict:
        return self._request("status")

    def wait_subscribed(self, nodes: Iterable, timeout_s: float = 30.0,
                        skip: Iterable[str] = ("/parameter_events", "/rosout")) -> List[str]:
        """Wait until the recorder has subscribed to the topic of every publisher of ``nodes``
        (but ``skip``) and each publisher has matched every subscription its graph knows of, the
        recorder's among them: nothing they publish from then on is lost. Returns the topics
        still missing at the timeout (empty: all)."""
        pubs = [(n, p) for n in nodes for p in n.publishers if p.topic_name not in set(skip)]
        deadline = time.monotonic() + timeout_s
        while True:
            recorded = set(self.status()["topics"])
            missing = sorted({p.topic_name for n, p in pubs
                              if p.topic_name not in recorded or not _matched(n, p)})
            if not missing or time.monotonic() > deadline:
                return missing
            time.sleep(0.05)

    def wait_counts(self, expected: Dict[str, int], timeout_s: float = 10.0) -> Dict[str, int]:
        """Wait until the recorder holds ``expected`` messages per topic; returns its counts."""
        deadline = time.monotonic() + timeout_s
        while True:
            counts = self.status()["counts"]
            if (all(counts.get(t, 0) >= n for t, n in expected.items())
                    or time.monotonic() > deadline):
                return counts
            time.sleep(0.05)

    def stop(self, timeout_s: float = 30.0) -> dict:
        """Finish the bag and end the child; returns its last counts."""
        try:
            reply = self._request("stop", timeout_s)
        finally:
            self.process.stdin.close()
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return reply

    def interrupt(self, timeout_s: float = 15.0) -> int:
        """End the child as Ctrl-C does (SIGINT: it finishes the bag); SIGKILL only if it does
        not exit within ``timeout_s`` (then ``biped bag recover`` saves the flushed part).
        Returns its exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


def _matched(node, pub) -> bool:
    subscribers = [i.node_name for i in node.get_subscriptions_info_by_topic(pub.topic_name)]
    return "recorder" in subscribers and pub.get_subscription_count() >= len(subscribers)


if __name__ == "__main__":
    raise SystemExit(_child())
