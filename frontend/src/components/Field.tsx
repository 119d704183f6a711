import type { ReactNode } from "react";

interface Props {
  id: string;
  label: string;
  error?: string;
  hint?: ReactNode;
  children: ReactNode;
}

/** A labelled form control with its hint and, when the server or the form refused it, its error. */
export default function Field({ id, label, error, hint, children }: Props) {
  return (
    <div className={error ? "field field-invalid" : "field"} data-field={id}>
      <label htmlFor={id}>{label}</label>
      {children}
      {hint && !error && <span className="small muted">{hint}</span>}
      {error && (
        <span className="field-error small" role="alert" id={`${id}-error`}>
          {error}
        </span>
      )}
    </div>
  );
}
