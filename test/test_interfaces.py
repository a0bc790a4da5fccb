"""Message types from data resolve among the installed interface packages only: a bag's schema
naming `this/msg/Foo` must not import the module `this` (it printed the Zen of Python)."""
import subprocess
import sys

from biped_msgs.msg import GaitPlan
from sensor_msgs.msg import JointState

from biped_planner.ros.interfaces import message_class


def test_installed_types_resolve():
    assert message_class("biped_msgs/msg/GaitPlan") is GaitPlan
    assert message_class("sensor_msgs/JointState") is JointState


def test_names_from_data_never_import_other_modules():
    code = ("import sys\n"
            "from biped_planner.ros.interfaces import message_class\n"
            "names = ['this/msg/Foo', 'antigravity/msg/Fly', 'os/msg/path',\n"
            "         'biped_msgs/msg/Nope', 'biped_msgs/srv/GaitPlan', '../msg/X',\n"
            "         'a/b/c/d', '']\n"
            "assert [message_class(n) for n in names] == [None] * len(names)\n"
            "assert not {'this', 'antigravity'} & set(sys.modules), sorted(sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Zen of Python" not in r.stdout


def test_replay_skips_a_topic_of_an_unknown_type_with_one_warning(tmp_path, domain):
    from conftest import ros_env
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from biped_controller.bags.writer import BagWriter

    with BagWriter(tmp_path / "bag") as writer:
        zen = writer.add_topic("/zen", "this/msg/Foo", definition="string data",
                               encoding="ros2msg")
        chatter = writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.write(zen, 1, serialize_message(String(data="x")))
        writer.write(chatter, 2, serialize_message(String(data="hello")))
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "replay",
                        str(tmp_path / "bag")], capture_output=True, text=True, timeout=120,
                       env=ros_env(domain))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "replayed 1 messages" in r.stdout and "/chatter: 1" in r.stdout
    warnings = [line for line in r.stderr.splitlines() if "not playing /zen" in line]
    assert len(warnings) == 1 and "Zen of Python" not in r.stdout + r.stderr
