"""Where annotation records go. Standalone runs append them to ``labels.jsonl`` in the run
directory; the file is also how a resumed run gets back the labels of its earlier sessions."""

import json
from pathlib import Path
from typing import Protocol

from backend.schemas.annotations import LabelRecord, PairLabelRecord

Record = LabelRecord | PairLabelRecord


class LabelSink(Protocol):
    def write(self, records: list[Record]) -> None: ...

    def previous_labels(self, prompt_sha256: str, model: str) -> dict[str, float | None]:
        """caption -> value (None for a parse failure) answered earlier with this prompt+model."""
        ...


class JsonlLabelSink:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, records: list[Record]) -> None:
        if not records:
            return
        lines = "".join(record.model_dump_json() + "\n" for record in records)
        # One write per batch: a crash leaves whole records, at worst a cut last line.
        with self.path.open("a") as f:
            f.write(lines)
            f.flush()

    def previous_labels(self, prompt_sha256: str, model: str) -> dict[str, float | None]:
        labels: dict[str, float | None] = {}
        if not self.path.exists():
            return labels
        for line in self.path.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # the cut last line of a killed run
            if (
                record.get("kind") == "label"
                and record["prompt_sha256"] == prompt_sha256
                and record["model"] == model
                and record["status"] != "rejected"
            ):
                labels[record["caption"]] = record["value"]
        return labels
