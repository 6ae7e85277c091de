"""Incomplete bags through the real graph (issue 12): a recorder that drops messages. The
episode is re-run until its bag is complete; a bag short on every try ends the campaign
with one line, and no row is stored for it."""
import pytest

from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.campaign import Campaign
from adverse_ros.errors import EpisodeError
from adverse_ros.attack.pool import MAX_TRIES
from cli.workers import EpisodeWorker, InProcessPool, WorkerSpec
from rosio.recorder import Recorder


class DroppingRecorder(Recorder):
    """Drops the 10th applied control of an episode whose bag name is in ``drops`` (its value:
    how many more episodes of that name lose it)."""

    drops: dict[str, int] = {}

    def start(self, path, metadata):
        super().start(path, metadata)
        left = self.drops.get(path.stem, 0)
        self.dropping, self.controls = left > 0, 0
        self.drops[path.stem] = max(0, left - 1)

    def _on(self, topic, raw):
        if topic == ct.APPLIED_CONTROL and self.writer is not None:
            self.controls += 1
            if self.dropping and self.controls == 10:
                return
        super()._on(topic, raw)


def test_a_bag_that_lost_a_frame_is_rerun_and_one_lost_on_every_try_is_never_stored(tmp_path):
    cfg = AttackConfig(scenario="straight", driver="expert", optimizer="random", budget=1)
    worker = EpisodeWorker(WorkerSpec(cfg, settle_s=1.0), recorder=DroppingRecorder)
    try:
        lines = []
        DroppingRecorder.drops = {"attack_0000": 1}
        Campaign(cfg, tmp_path / "once", pool=InProcessPool(worker), log=lines.append).run(
            progress=False)
        assert lines[0].startswith("attack_0000: bag attack_0000.mcap incomplete "
                                   "(/ego/applied_control ")
        assert lines[-1] == "attack_0000: complete on try 2 (local:0)"
        ep = read_episode(tmp_path / "once" / "bags" / "attack_0000.mcap")
        assert ep.counts[ct.APPLIED_CONTROL] == ep.counts[ct.IMAGE] - 1 > 60

        DroppingRecorder.drops = {"attack_0000": MAX_TRIES}
        campaign = Campaign(cfg, tmp_path / "always", pool=InProcessPool(worker), log=lines.append)
        with pytest.raises(EpisodeError, match=r"^attack_0000 gave up after 3 tries, no row "
                                               r"stored; last: bag attack_0000.mcap incomplete "
                                               r"\(/ego/applied_control \d+ of \d+\)$"):
            campaign.run(progress=False)
        assert campaign.store.n_attacks == 0 and campaign.store.baseline() is not None
        assert sorted(p.name for p in (tmp_path / "always" / "bags").iterdir()) == ["baseline.mcap"]
    finally:
        worker.close()
