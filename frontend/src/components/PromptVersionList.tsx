import type { PromptVersion } from "../types";
import { PROMPT_KINDS, groupVersionsByKind } from "../versions";

interface Props {
  versions: PromptVersion[];
  selectedId: number | null;
  onSelect: (id: number) => void;
}

export default function PromptVersionList({ versions, selectedId, onSelect }: Props) {
  const groups = groupVersionsByKind(versions);
  return (
    <div>
      {PROMPT_KINDS.map((kind) => (
        <div key={kind} className="kind-group" data-testid={`kind-${kind}`}>
          <h3>{kind}</h3>
          {groups[kind].length === 0 ? (
            <p className="muted small">No {kind} prompts.</p>
          ) : (
            <ul className="list">
              {groups[kind].map((v) => (
                <li key={v.id}>
                  <button
                    type="button"
                    className={v.id === selectedId ? "item item-selected" : "item"}
                    aria-pressed={v.id === selectedId}
                    onClick={() => onSelect(v.id)}
                  >
                    <strong>
                      v{v.version}
                      {v.production && <span className="badge production" title="What launches pin when they name no version"> production</span>}
                    </strong>
                    <span className="muted small">
                      {v.author} · {v.parser}
                      {v.note ? ` · ${v.note}` : ""}
                    </span>
                  </button>
                </li>
              ))}
            </ul>
          )}
        </div>
      ))}
    </div>
  );
}
