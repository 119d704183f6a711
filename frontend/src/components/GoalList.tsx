import type { Goal } from "../types";

interface Props {
  goals: Goal[];
  selected: string | null;
  onSelect: (name: string) => void;
}

export default function GoalList({ goals, selected, onSelect }: Props) {
  if (goals.length === 0) return <p className="muted">No goals defined.</p>;
  return (
    <ul className="list">
      {goals.map((g) => (
        <li key={g.id}>
          <button
            type="button"
            className={g.name === selected ? "item item-selected" : "item"}
            aria-pressed={g.name === selected}
            onClick={() => onSelect(g.name)}
          >
            <strong>{g.name}</strong>
            <span className="muted small">{g.description}</span>
          </button>
        </li>
      ))}
    </ul>
  );
}
