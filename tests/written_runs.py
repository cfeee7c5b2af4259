"""Runs written to a trajectory: one run, and a run beside the same run stopped and resumed
from its file."""
import hsim


def written(sc, until, path):
    """Scene ``sc`` (with its ``output`` section) run to ``until`` into the trajectory ``path``."""
    sim = hsim.Simulation(dict(sc, output=dict(sc["output"], path=str(path))))
    sim.attach_output()
    sim.run(until=until)
    sim.close()
    return sim


def whole_and_resumed(sc, t_mid, t_end, tmp_path):
    """``(whole, part, resumed)``: scene ``sc`` run to ``t_end`` into ``whole.h5``; run again
    to ``t_mid`` into ``part.h5``; and resumed from that file's last checkpoint, appending to
    it, to ``t_end``."""
    whole = written(sc, t_end, tmp_path / "whole.h5")
    part = written(sc, t_mid, tmp_path / "part.h5")
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "part.h5")
    resumed.attach_output(tmp_path / "part.h5", resume=True)
    resumed.run(until=t_end)
    resumed.close()
    return whole, part, resumed
