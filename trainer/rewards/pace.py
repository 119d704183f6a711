"""How many gradient steps the reward model is owed, and by which of its two threads.

The ceiling is the paper's schedule (§3.1): a session of ``per_arrival`` steps each time labels
arrive while the dataset is below the 25k switch, then one step per APPO update. The feedback
thread ("spare", by default in the kernel's idle class) runs it on cycles the agent leaves, so
on a host with spare cycles the reward model costs the agent nothing.

A host kept fully busy leaves none, and a reward model that never trains pays nothing (at nice 19
a classification run got 91 steps in 150k env steps and rewarded no caption). So a second thread
at normal priority ("floor") takes the steps the spare one has not whenever the model falls
behind min(``floor`` x APPO updates, the paper's schedule), counted from the first update with
training data. The floor never asks for more than the paper's schedule would have taken by then:
before the 25k switch that is 32 steps per arrival, and training faster on few labels is the
overfitting the switch exists to prevent. The default floor (trainer/methods.py) is 0.5 on the
CPU, the rate the paper's own label arrivals bought before its switch (32 steps per arrival of
100 labels, one arrival every ~60 APPO updates of 4,096 steps), and 1 on a GPU, the paper's
continuous cadence, where a step costs the CPU little.

The floor thread waits until ``floor_chunk`` steps are owed, so that a model is published (a copy
and a scoring of the cached captions) once per chunk rather than after every step, and so that a
spare thread keeping up within a chunk is left to do so. While a chunk is owed the spare thread
takes no further step (it gives way mid-session), and neither ever waits for the other's
gradient: the model's lock is held only to copy weights and to apply a step
(OnlineRewardModel.update).

Everything here is counting under one lock: appo_update() runs in the learner's thread, once per
APPO update, and must stay as cheap as a few integer updates.
"""

import threading


class Pace:
    def __init__(self, per_arrival: int = 32, floor: float = 0.5, floor_chunk: int = 8) -> None:
        if floor < 0:
            raise ValueError(f"floor must be >= 0 reward-model steps per APPO update, not {floor}")
        self.per_arrival = per_arrival
        self.floor = floor
        self.floor_chunk = floor_chunk
        self.appo_updates = 0  # those with training data, since counting began
        self.due = 0  # the steps the paper's schedule would have taken since counting began
        self._baseline_steps: int | None = None  # the model's steps when counting began
        self._credit = 0  # continuous phase: one step per APPO update, not yet taken
        self._session_pending = False
        self._lock = threading.Lock()

    def arrival(self, steps: int, continuous: bool) -> None:
        """Labels arrived (the model has taken ``steps``): before the switch a session is due;
        arrivals before the spare thread starts it merge into it."""
        if continuous:
            return
        with self._lock:
            self._begin(steps)
            self.due += self.per_arrival
            self._session_pending = True

    def appo_update(self, steps: int, continuous: bool) -> tuple[bool, bool]:
        """Count one APPO update with training data; returns (spare work is due, the floor
        thread is owed a chunk)."""
        with self._lock:
            self._begin(steps)
            self.appo_updates += 1
            if continuous:
                self.due += 1
                # A backlog larger than one session is not worth keeping: the spare cycles it
                # waited for did not come, and the floor covers what must be taken.
                self._credit = min(self._credit + 1, self.per_arrival)
            return self._credit > 0, self._owed(steps) >= self.floor_chunk

    def spare_steps(self, steps: int, continuous: bool) -> int:
        """The session the spare thread may run now (0: wait), taken from what is due."""
        with self._lock:
            if self._owed(steps) >= self.floor_chunk:
                return 0  # the floor thread's turn
            if continuous:
                n, self._credit = self._credit, 0
                return n
            if self._session_pending:
                self._session_pending = False
                return self.per_arrival
            return 0

    def floor_steps(self, steps: int) -> int:
        """The steps the floor thread must take now: all that is owed, once a chunk is."""
        with self._lock:
            owed = self._owed(steps)
            return owed if owed >= self.floor_chunk else 0

    def took(self, n: int) -> None:
        """The floor thread took n steps: they count against the continuous phase's credit."""
        with self._lock:
            self._credit = max(0, self._credit - n)

    def nothing_to_train(self, steps: int) -> None:
        """Only held-out examples so far: nothing is owed for what came before."""
        with self._lock:
            self.appo_updates = self.due = self._credit = 0
            self._baseline_steps = steps

    def _begin(self, steps: int) -> None:
        if self._baseline_steps is None:
            self._baseline_steps = steps

    def _owed(self, steps: int) -> int:
        if self._baseline_steps is None:
            return 0
        wanted = min(int(self.floor * self.appo_updates), self.due)
        return wanted - (steps - self._baseline_steps)
