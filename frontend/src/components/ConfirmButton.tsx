// A button that asks before it acts: the first click shows the question beside a button that
// does it and one that does not, so a stray click never cancels a run or revokes a token.
import { useState } from "react";

interface Props {
  label: string;
  question: string;
  /** The second button's label: says exactly what will happen ("Cancel run #4"). */
  confirm: string;
  onConfirm: () => void;
  className?: string;
  title?: string;
}

export default function ConfirmButton({ label, question, confirm, onConfirm, className = "danger", title }: Props) {
  const [asking, setAsking] = useState(false);
  if (!asking) {
    return (
      <button type="button" className={className} title={title} onClick={() => setAsking(true)}>
        {label}
      </button>
    );
  }
  return (
    <span className="confirm" role="group" aria-label={question}>
      {question}{" "}
      <button
        type="button"
        className={className}
        onClick={() => {
          setAsking(false);
          onConfirm();
        }}
      >
        {confirm}
      </button>
      <button type="button" className={className.includes("small") ? "small" : undefined} onClick={() => setAsking(false)}>
        Keep it
      </button>
    </span>
  );
}
