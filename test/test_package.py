"""The repository is a correct ament_python package: colcon builds it, ``ros2 run`` finds it."""

import ast
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from patience import patience

from conftest import ROOT

VENV_BIN = Path(sys.executable).parent


def test_package_xml_declares_every_ros_dependency():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "ssmr_stabilizer"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root if e.tag in ("exec_depend", "depend")}
    # Every ROS package imported by the code must be a run dependency.
    imported = set()
    for path in [*ROOT.glob("ssmr_*/*.py"), *ROOT.glob("launch/*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                imported.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                imported.update(a.name.split(".")[0] for a in node.names)
    ros = {m for m in imported if m.endswith(("_msgs", "_srvs", "_interfaces"))
           or m in ("rclpy", "launch", "launch_ros")}
    ros -= {"rcl_interfaces"}  # part of rclpy's own dependencies
    assert ros, "no ROS imports found: the scan is broken"
    assert ros <= deps, f"missing in package.xml: {sorted(ros - deps)}"


def test_setup_cfg_installs_executables_where_ros2_run_looks():
    cfg = (ROOT / "setup.cfg").read_text()
    assert "install_scripts=$base/lib/ssmr_stabilizer" in cfg
    assert "script_dir=$base/lib/ssmr_stabilizer" in cfg
    assert (ROOT / "resource" / "ssmr_stabilizer").exists()


@pytest.fixture(scope="module")
def colcon_ws(tmp_path_factory):
    if not (VENV_BIN / "colcon").exists():
        pytest.fail("colcon is not installed in the venv (see requirements.txt)")
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "ssmr_stabilizer"
    src.parent.mkdir()
    # Only what git tracks (no .venv, no runs), like a fresh clone.
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            (src / f).write_bytes((ROOT / f).read_bytes())
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV_BIN.parent))
    r = subprocess.run([str(VENV_BIN / "colcon"), "build", "--base-paths", "src"], cwd=ws,
                       env=env, capture_output=True, text=True, timeout=patience(300))
    assert r.returncode == 0, r.stdout + r.stderr
    return ws


@pytest.mark.slow
def test_colcon_build_and_ament_index(colcon_ws):
    prefix = colcon_ws / "install" / "ssmr_stabilizer"
    code = ("from ament_index_python.packages import get_package_prefix as p;"
            "print(p('ssmr_stabilizer'))")
    env = dict(os.environ, AMENT_PREFIX_PATH=f"{prefix}{os.pathsep}{VENV_BIN.parent}")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.strip()
    assert Path(out) == prefix
    # What `ros2 run ssmr_stabilizer X` executes: <prefix>/lib/ssmr_stabilizer/X
    lib = prefix / "lib" / "ssmr_stabilizer"
    for exe in ("ssmr_sim", "ssmr_controller", "ssmr_experiment"):
        assert os.access(lib / exe, os.X_OK), exe
    share = prefix / "share" / "ssmr_stabilizer"
    assert (share / "package.xml").exists()
    assert (share / "config" / "paper_gamma8.yaml").exists()
    for name in ("stabilize.launch.py", "two_robots.launch.py"):  # what `ros2 launch` finds
        assert (share / "launch" / name).exists(), name


@pytest.mark.slow
def test_installed_executable_runs_from_the_install_space(colcon_ws):
    prefix = colcon_ws / "install" / "ssmr_stabilizer"
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / \
        "site-packages"
    env = dict(os.environ, PYTHONPATH=str(site))
    exe = prefix / "lib" / "ssmr_stabilizer" / "ssmr_controller"
    # The script's shebang is the build's python; run it and ask where the code came from.
    code = ("import runpy,sys,ssmr_control; print(ssmr_control.__file__)")
    where = subprocess.run([sys.executable, "-c", code], env=env, cwd=colcon_ws,
                           capture_output=True, text=True, check=True).stdout
    assert str(site) in where
    r = subprocess.run([str(exe), "--ros-args", "-p", "gamma:=-1.0"], env=env, cwd=colcon_ws,
                       capture_output=True, text=True, timeout=patience(60))
    assert r.returncode == 2
    assert "'gamma'" in r.stderr and "> 0" in r.stderr


@pytest.mark.slow
def test_colcon_test_runs_the_suite(colcon_ws):
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV_BIN.parent))
    r = subprocess.run([str(VENV_BIN / "colcon"), "test", "--base-paths", "src",
                        "--pytest-args", "-k", "test_params or test_transform"],
                       cwd=colcon_ws, env=env, capture_output=True, text=True, timeout=patience(300))
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run([str(VENV_BIN / "colcon"), "test-result", "--all"], cwd=colcon_ws,
                       env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout
    m = re.search(r"Summary: (\d+) tests, 0 errors, 0 failures", r.stdout)
    assert m and int(m.group(1)) > 0, r.stdout


#: Our packages, and which of ours each may import (the layers of the design: the pure
#: cores at the bottom, the rclpy shell beside them, the tools on top).
LAYERS = {
    "ssmr_common": set(),
    "ssmr_live": {"ssmr_common"},  # the live view's messages, no ROS
    # the shell; its live feed also names the controller's modes and position bound
    "ssmr_ros": {"ssmr_common", "ssmr_live", "ssmr_control"},
    "ssmr_control": {"ssmr_common"},
    "ssmr_sim": {"ssmr_common"},
    "ssmr_study": {"ssmr_common", "ssmr_control", "ssmr_sim", "ssmr_live"},
    "ssmr_bag": {"ssmr_common", "ssmr_ros", "ssmr_control", "ssmr_sim", "ssmr_study"},
    "ssmr_launch": {"ssmr_common", "ssmr_ros", "ssmr_control", "ssmr_sim", "ssmr_study",
                    "ssmr_bag", "ssmr_live"},
}
#: The nodes: the only modules of a core package that may import ROS and the shell.
SHELLS = {"ssmr_control/controller_node.py", "ssmr_sim/sim_node.py"}
ROS = ("rclpy", "rcl_interfaces", "nav_msgs", "geometry_msgs", "std_msgs", "std_srvs",
       "rosgraph_msgs", "diagnostic_msgs", "visualization_msgs", "tf2_msgs", "lifecycle_msgs",
       "launch", "launch_ros")


def _is_main_guard(node: ast.AST) -> bool:
    """``if __name__ == "__main__":``"""
    t = getattr(node, "test", None)
    return (isinstance(node, ast.If) and isinstance(t, ast.Compare)
            and isinstance(t.left, ast.Name) and t.left.id == "__name__"
            and len(t.comparators) == 1 and isinstance(t.comparators[0], ast.Constant)
            and t.comparators[0].value == "__main__")


def _walk(tree: ast.AST, entry: bool):
    """ast.walk, without what runs only as the program (``entry=False``)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        if not entry and _is_main_guard(node):
            continue
        yield node
        todo.extend(ast.iter_child_nodes(node))


def _imports(path: Path, entry: bool = True) -> list[str]:
    """Every module ``path`` imports, at the top or inside a function, as absolute names;
    ``entry=False``: not those under ``if __name__ == "__main__":`` (they run only when the
    file is the program, never on an import, so they close no import circle)."""
    pkg = path.parent.name
    out = []
    for node in _walk(ast.parse(path.read_text()), entry):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                base = node.module
            elif node.level == 1:
                base = f"{pkg}.{node.module}" if node.module else pkg
            else:
                continue
            if base in LAYERS:  # from pkg import module
                out += [f"{base}.{a.name}" for a in node.names]
            else:
                out.append(base)
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names]
    return out


def _modules() -> dict[str, Path]:
    return {f"{p.parent.name}.{p.stem}": p for pkg in LAYERS for p in (ROOT / pkg).glob("*.py")}


def test_packages_import_only_the_layers_below_them_and_the_cores_no_ros():
    """Cores (control, sim) never import each other, ROS or the shell, except their node;
    the pure helpers import none of ours; the offline study imports no ROS."""
    assert set(LAYERS) <= {p.parent.name for p in ROOT.glob("ssmr_*/__init__.py")}
    for name, path in _modules().items():
        pkg = name.split(".")[0]
        rel = f"{pkg}/{path.name}"
        allowed = LAYERS[pkg] | {pkg} | ({"ssmr_ros", "ssmr_live"} if rel in SHELLS else set())
        for imp in _imports(path):
            top = imp.split(".")[0]
            if top in LAYERS:
                assert top in allowed, f"{rel} imports {imp}"
            elif top in ROS:
                assert pkg in ("ssmr_ros", "ssmr_bag", "ssmr_launch") or rel in SHELLS, (
                    f"{rel} imports {imp}")


def test_no_import_circles():
    """No module reaches itself through imports, lazy ones inside functions included."""
    mods = _modules()
    graph = {m: {i for i in _imports(p, entry=False) if i in mods and i != m}
             for m, p in mods.items()}
    done: set[str] = set()

    def visit(m: str, path: list[str]) -> None:
        if m in path:
            pytest.fail("import circle: " + " -> ".join([*path[path.index(m):], m]))
        if m in done:
            return
        for n in sorted(graph[m]):
            visit(n, [*path, m])
        done.add(m)

    for m in sorted(graph):
        visit(m, [])


def test_every_qos_comes_from_the_qos_module():
    """No publisher or subscription of ours takes a bare depth: each QoS has its reason in
    ssmr_ros/qos.py."""
    for name, path in _modules().items():
        if name == "ssmr_ros.qos" or name == "ssmr_bag.synthetic":  # synthetic: the test's writer
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("create_publisher", "create_subscription")):
                for arg in [*node.args, *(k.value for k in node.keywords)]:
                    assert not (isinstance(arg, ast.Constant) and type(arg.value) is int), (
                        f"{path.name}:{node.lineno}: {node.func.attr} with a bare depth")
                    assert not (isinstance(arg, ast.Call) and getattr(arg.func, "id", "")
                                == "QoSProfile"), f"{path.name}:{node.lineno}: QoSProfile here"
