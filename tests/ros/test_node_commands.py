"""Commands over real DDS: bad ones rejected and counted, a load step against the static
solution, a governed speed change seen in the spectrum of ~/contact_force."""
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from cfgstts_ros.model import load_params, static_solution
from cfgstts_ros.ros.conversions import table_from_message, time_to_ns

NS = "/gearbox"
FS = 20000.0


def values(status):
    return {kv.key: kv.value for kv in status.values}


def commands_status(probe):
    d = probe.messages("/diagnostics")
    if not d:
        return None
    return values([s for s in d[-1].status if s.name.endswith("commands")][0])


def concat(msgs):
    return np.concatenate([table_from_message(m)[1] for m in msgs])


def test_bad_commands_are_rejected_counted_and_output_continues(gearbox, ros_probe):
    probe = ros_probe()
    cf = f"{NS}/contact_force"
    probe.subscribe(cf, Float64MultiArray)
    probe.subscribe(f"{NS}/operating_point", JointState)
    probe.subscribe("/diagnostics", DiagnosticArray)
    node = gearbox("-p", "real_time_factor:=1.0", "-p", "ramp_s:=0.0")
    assert probe.wait_for(lambda: probe.count(cf) >= 5, 60), node.output()
    tin = probe.publisher(f"{NS}/cmd/input_torque", Float64MultiArray)
    tld = probe.publisher(f"{NS}/cmd/load_torque", Float64MultiArray)
    spd = probe.publisher(f"{NS}/cmd/speed", Float64)
    assert probe.wait_for(lambda: tin.get_subscription_count() and tld.get_subscription_count()
                          and spd.get_subscription_count(), 10)

    # a good command first: it must stay in force through all the bad ones
    tin.publish(Float64MultiArray(data=[2000.0, 2100.0]))
    op = f"{NS}/operating_point"
    assert probe.wait_for(lambda: list(probe.messages(op)[-1].effort[:2]) == [2000.0, 2100.0], 10)

    two_d = Float64MultiArray(data=[1.0, 2.0])
    two_d.layout.dim = [MultiArrayDimension(label="rows", size=2, stride=2),
                        MultiArrayDimension(label="cols", size=1, stride=1)]
    bad_in = [Float64MultiArray(data=[1.0]),                       # length
              Float64MultiArray(data=[1.0, 2.0, 3.0]),             # length
              Float64MultiArray(data=[float("nan"), 1.0]),         # nonfinite
              Float64MultiArray(data=[float("inf"), 1.0]),         # nonfinite
              Float64MultiArray(data=[20000.0, 1.0]),              # range
              two_d]                                               # layout
    bad_ld = [Float64MultiArray(data=[]), Float64MultiArray(data=[1e6, 0.0])]
    bad_sp = [Float64(data=float("nan")), Float64(data=50000.0), Float64(data=-1.0)]
    for m in bad_in:
        tin.publish(m)
    for m in bad_ld:
        tld.publish(m)
    for m in bad_sp:
        spd.publish(m)
    n0 = probe.count(cf)

    def counted():
        c = commands_status(probe)
        return c is not None and c.get("rejected_total") == "11"
    assert probe.wait_for(counted, 5), (commands_status(probe), node.output())
    c = commands_status(probe)
    assert (c["rejected.input_torque"], c["rejected.load_torque"], c["rejected.speed"]) == ("6", "2", "3")
    assert (c["rejected_reason.length"], c["rejected_reason.nonfinite"], c["rejected_reason.range"],
            c["rejected_reason.layout"]) == ("3", "3", "4", "1")
    assert c["accepted.input_torque"] == "1" and c["input_torque_Nm"] == "2000,2100"
    # output went on, on the last good command
    assert probe.wait_for(lambda: probe.count(cf) >= n0 + 20, 5)
    assert list(probe.messages(op)[-1].effort[:2]) == [2000.0, 2100.0]
    out = node.output()
    assert "rejected command on cmd/input_torque: input_torque: 1 values [1.0]: allowed exactly 2" in out


def test_upper_load_step_follows_the_static_solution(gearbox, ros_probe):
    probe = ros_probe()
    cf, op = f"{NS}/contact_force", f"{NS}/operating_point"
    probe.subscribe(cf, Float64MultiArray)
    probe.subscribe(op, JointState)
    gearbox("-p", "real_time_factor:=2.0", "-p", "ramp_s:=0.02")
    assert probe.wait_for(lambda: probe.count(cf) >= 40, 60)      # 0.8 s of sim
    pub = probe.publisher(f"{NS}/cmd/load_torque", Float64MultiArray)
    pub.publish(Float64MultiArray(data=[12000.0, 1130.0]))
    n = probe.count(cf)
    assert probe.wait_for(lambda: probe.count(cf) >= n + 60, 20)   # + 1.2 s
    # the sim time at which the command took effect: first chunk whose applied load moved
    step_ns = min(time_to_ns(m.header.stamp) for m in probe.messages(op) if m.effort[2] != 19530.0)
    data = concat(probe.messages(cf))
    t = data[:, 0]
    t_step = step_ns / 1e9 - 0.02
    before = data[(t > 0.3) & (t <= t_step)]
    after = data[t > t_step + 0.4]
    assert len(before) >= 0.3 * FS and len(after) >= 0.5 * FS
    p = load_params()
    s0 = static_solution(p, (2136.0, 2136.0), (19530.0, 1130.0)).contact_force_N
    s1 = static_solution(p, (2136.0, 2136.0), (12000.0, 1130.0)).contact_force_N
    for col in (1, 2):   # left_input_upper, right_input_upper
        measured = after[:, col].mean() / before[:, col].mean()
        predicted = s1[col - 1] / s0[col - 1]
        assert measured < 1.0 and predicted < 1.0
        assert abs(measured - predicted) < 0.25 * (1.0 - predicted), (col, measured, predicted)


def mesh_peak_hz(force, fs=FS):
    """Strongest line between 1.8 and 3.5 kHz: holds the mesh frequency at both speeds
    (2913 and 2300 Hz) but not the backlash subharmonics (Tm x 2, x 4) nor 2 x fm."""
    x = force - force.mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    f = np.fft.rfftfreq(len(x), 1 / fs)
    band = (f > 1800) & (f < 3500)
    return f[band][np.argmax(spec[band])]


def test_governed_speed_change_moves_the_mesh_frequency(gearbox, ros_probe):
    probe = ros_probe()
    cf, op = f"{NS}/contact_force", f"{NS}/operating_point"
    probe.subscribe(cf, Float64MultiArray)
    probe.subscribe(op, JointState)
    gearbox("-p", "speed_mode:=governed", "-p", "real_time_factor:=2.0")
    assert probe.wait_for(lambda: probe.count(cf) >= 40, 60)
    f0 = mesh_peak_hz(concat(probe.messages(cf)[-25:])[:, 1])
    assert abs(f0 - 7600 / 60 * 23) < 10, f0          # 2913 Hz at rated speed
    pub = probe.publisher(f"{NS}/cmd/speed", Float64)
    pub.publish(Float64(data=6000.0))
    n = probe.count(cf)
    assert probe.wait_for(lambda: probe.count(cf) >= n + 100, 30)     # + 2 s of sim
    f1 = mesh_peak_hz(concat(probe.messages(cf)[-25:])[:, 1])         # last 0.5 s
    assert abs(f1 - 6000 / 60 * 23) < 10, f1          # 2300 Hz
    speed = probe.messages(op)[-1].velocity[0] * 60 / (2 * np.pi)
    assert abs(speed - 6000.0) < 30, speed


def test_blown_up_simulator_reports_error_and_reset_recovers(gearbox, ros_probe, tmp_path):
    """A model whose blow-up guard is 1.5 x the static scale, then 3 x the rated torques."""
    import yaml
    from cfgstts_ros.model import default_config_path
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_srvs.srv import Trigger
    cfg = yaml.safe_load(default_config_path().read_text())
    cfg["integrator"]["blowup_factor"] = 1.5
    model = tmp_path / "touchy.yaml"
    model.write_text(yaml.safe_dump(cfg))
    probe = ros_probe()
    cf = f"{NS}/contact_force"
    probe.subscribe(cf, Float64MultiArray)
    probe.subscribe("/diagnostics", DiagnosticArray)
    node = gearbox("-p", f"model_config:={model}", "-p", "ramp_s:=0.0", "-p", "real_time_factor:=2.0")
    assert probe.wait_for(lambda: probe.count(cf) >= 5, 60), node.output()
    tin = probe.publisher(f"{NS}/cmd/input_torque", Float64MultiArray)
    tld = probe.publisher(f"{NS}/cmd/load_torque", Float64MultiArray)
    assert probe.wait_for(lambda: tin.get_subscription_count() and tld.get_subscription_count(), 10)
    tld.publish(Float64MultiArray(data=[3 * 19530.0, 3 * 1130.0]))
    tin.publish(Float64MultiArray(data=[3 * 2136.0, 3 * 2136.0]))

    def sim_status():
        d = probe.messages("/diagnostics")
        return [s for s in d[-1].status if s.name.endswith("simulation")][0] if d else None
    assert probe.wait_for(lambda: sim_status() is not None
                          and sim_status().level == DiagnosticStatus.ERROR, 10), node.output()
    assert "blew up" in sim_status().message
    n = probe.count(cf)
    assert probe.wait_for(lambda: False, 0.5) is False
    assert probe.count(cf) <= n + 1          # stopped stepping, still alive
    assert node.proc.poll() is None
    r = probe.call(Trigger, f"{NS}/reset", Trigger.Request())
    assert r is not None and r.success
    assert probe.wait_for(lambda: probe.count(cf) >= n + 10, 10)
    assert probe.wait_for(lambda: sim_status().level == DiagnosticStatus.OK, 5), sim_status()
