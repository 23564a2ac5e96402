"""Training in a background thread so the UI stays responsive.

`TrainingJob` runs `aero.Trainer.train` on a worker thread; the progress callback (called by the
library on that thread after every PPO update) only stores numbers. The UI side polls the job
from a `bpy.app.timers` callback, which runs on Blender's main thread, so every `bpy` call
stays on the main thread.
"""

import threading
import time


class TrainingJob:
    """One training run: start(), then poll `progress`/`done` and read `result` or `error`."""

    def __init__(self, trainer, steps: int):
        self.trainer = trainer
        self.steps = int(steps)
        self.lock = threading.Lock()
        self.progress = None  # last aero.trainer.Progress
        self.updates = 0
        self.done = False
        self.error = None
        self.cancel_requested = False
        self.started = time.monotonic()
        self.thread = threading.Thread(target=self._run, name="aero-training", daemon=True)

    def start(self):
        self.thread.start()
        return self

    def cancel(self):
        """Asks the trainer to stop after the current update (the run ends cleanly)."""
        self.cancel_requested = True

    def _on_progress(self, progress):
        with self.lock:
            self.progress = progress
            self.updates += 1
        return not self.cancel_requested

    def _run(self):
        try:
            self.trainer.train(self.steps, progress=self._on_progress)
        except Exception as e:  # reported on the main thread by the poller
            self.error = e
        finally:
            self.done = True

    def fraction(self) -> float:
        """Share of the requested environment steps done, 0..1."""
        with self.lock:
            p = self.progress
        if p is None or self.steps == 0:
            return 0.0
        return min(1.0, p.step / self.steps)

    def status_line(self) -> str:
        with self.lock:
            p = self.progress
        if p is None:
            return "Aero: training started…"
        return (
            f"Aero: training {100 * self.fraction():.0f}% — step {p.step}/{self.steps}, "
            f"mean reward {p.mean_reward:+.4f}"
        )
