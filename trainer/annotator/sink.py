"""Where annotation records go. Standalone runs append them to ``labels.jsonl`` in the run
directory; the file is also how a resumed run gets back the labels of its earlier sessions."""

import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from oni_core.annotations import LabelRecord, PairLabelRecord, Preference

Record = LabelRecord | PairLabelRecord


class LabelSink(Protocol):
    def write(self, records: Sequence[Record]) -> None: ...

    def previous_labels(self, prompt_sha256: str, model: str) -> dict[str, float | None]:
        """caption -> value (None for a parse failure) answered earlier with this prompt+model."""
        ...

    def previous_pairs(self, prompt_sha256: str, model: str) -> dict[tuple[str, str], Preference]:
        """(caption_a, caption_b) -> preference, for the pairs answered earlier (parsed only)."""
        ...


class JsonlLabelSink:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, records: Sequence[Record]) -> None:
        if not records:
            return
        lines = "".join(record.model_dump_json() + "\n" for record in records)
        # One write per batch: a crash leaves whole records, at worst a cut last line.
        with self.path.open("a") as f:
            f.write(lines)
            f.flush()

    def previous_labels(self, prompt_sha256: str, model: str) -> dict[str, float | None]:
        return {
            record["caption"]: record["value"]
            for record in self._records("label", prompt_sha256, model)
            if record["status"] != "rejected"
        }

    def previous_pairs(self, prompt_sha256: str, model: str) -> dict[tuple[str, str], Preference]:
        return {
            (record["caption_a"], record["caption_b"]): record["preference"]
            for record in self._records("pair", prompt_sha256, model)
            if record["status"] == "ok"
        }

    def _records(self, kind: str, prompt_sha256: str, model: str) -> Iterator[dict[str, Any]]:
        if not self.path.exists():
            return
        for line in self.path.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # the cut last line of a killed run
            if (
                record.get("kind") == kind
                and record["prompt_sha256"] == prompt_sha256
                and record["model"] == model
            ):
                yield record
