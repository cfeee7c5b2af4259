"""Runs written to a trajectory: one run, its checkpoints, and a run beside the same run
stopped and resumed from its file."""
import hsim
from hsim.io.checkpoint import GROUP, checkpoint_count, open_for_read, read_checkpoint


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


def checkpoints(path):
    """Every checkpoint row the file ``path`` holds, in the order written."""
    with open_for_read(path) as f:
        return [read_checkpoint(f[GROUP], k) for k in range(checkpoint_count(f[GROUP]))]
