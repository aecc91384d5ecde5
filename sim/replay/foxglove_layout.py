"""foxglove-layout.json beside run.mcap: a Foxglove layout (built with the
Foxglove SDK's layouts module) that shows the recording without set-up --
the 3D panel seen from above in the frame "field", the robots' states over
time, their positions plotted, and the decisions and faults as logs.
Foxglove: open run.mcap, then Layouts -> Import from file."""
import foxglove.layouts as fl


def layout(ids, centre=(0.0, 0.0), size=40.0):
    """The layout for robots `ids`, the camera above `centre` (m) seeing
    about `size` metres."""
    scene = fl.ThreeDeePanel(title="field", config=fl.ThreeDeeConfig(
        follow_tf="field", fixed_frame="field", follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(
            perspective=False, distance=float(size),
            target_offset=(float(centre[0]), float(centre[1]), 0.0)),
        topics={"/field": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/robots": fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    states = fl.StateTransitionsPanel(title="robot states", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value="/robot/%d/state.name" % i, label="R%d" % i)
               for i in ids]))
    plot = fl.PlotPanel(title="x (m)", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value="/robot/%d/pose.pose.position.x" % i, label="R%d" % i)
        for i in ids]))
    decisions = fl.LogPanel(title="decisions", config=fl.LogConfig(topic_to_render="/decisions"))
    faults = fl.LogPanel(title="faults", config=fl.LogConfig(topic_to_render="/faults"))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=states), fl.SplitItem(content=plot),
        fl.SplitItem(content=decisions), fl.SplitItem(content=faults)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=right)]))


def write(path, ids, centre=(0.0, 0.0), size=40.0):
    with open(path, "w") as f:
        f.write(layout(ids, centre, size).to_json())
        f.write("\n")
    return path
