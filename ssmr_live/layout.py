"""The Foxglove layout that ships (``foxglove/stabilize.json``), built with foxglove-sdk's
``foxglove.layouts`` from the live view's channels (:mod:`ssmr_live.view`).

    python -m ssmr_live.layout > foxglove/stabilize.json   # test_layouts.py checks it is so

Left: the 3D panel, fixed frame odom, following base_link (the pose, the scene). Right, top
to bottom: the errors x̃, ỹ, θ̃; the command v_x, omega and their limits; |v_x omega| against
Gamma (18); the ICR against [-a, b]; the diagnostics (Log panel). Plot paths are the
Foxglove message paths ``/channel.field``.
"""

from __future__ import annotations

import sys


def _series(channel: str, fields: dict[str, str]):
    import foxglove.layouts as fl

    return [fl.PlotSeries(value=f"{channel}.{f}", label=label) for f, label in fields.items()]


def build():
    """The layout object (``.to_json()`` is the file)."""
    import foxglove.layouts as fl

    def plot(title: str, series):
        return fl.SplitItem(content=fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=series, show_legend=True)))

    three_d = fl.ThreeDeePanel(title="robot", config=fl.ThreeDeeConfig(
        fixed_frame="odom", follow_tf="base_link", follow_mode="follow-position",
        topics={"/ssmr/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    plots = fl.SplitContainer(direction="column", items=[
        plot("errors (m, rad)", _series("/ssmr/errors", {
            "x_err": "x error (m)", "y_err": "y error (m)", "theta_err": "theta error (rad)"})),
        plot("command and limits", _series("/ssmr/command", {
            "v_x": "v_x (m/s)", "omega": "omega (rad/s)", "v_max": "v_max (0: none)",
            "omega_max": "omega_max (0: none)"})),
        plot("|v_x omega| against Gamma (18)", _series("/ssmr/gamma", {
            "abs_vx_omega": "|v_x omega| (m/s^2)", "gamma": "Gamma (m/s^2)"})),
        plot("ICR against [-a, b]", _series("/ssmr/icr", {
            "x_icr": "x_ICR (m)", "minus_a": "-a (m)", "b": "b (m)"})),
        plot("mode", _series("/ssmr/mode", {"mode": "mode"})),
        fl.SplitItem(content=fl.LogPanel(title="diagnostics", config=fl.LogConfig(
            topic_to_render="/ssmr/diagnostics"))),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d),
        fl.SplitItem(proportion=2, content=plots),
    ]))


def main() -> int:
    import json

    print(json.dumps(json.loads(build().to_json()), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
