import { useState, type FormEvent } from "react";
import { setAdminToken, useAdminToken } from "../auth";

/** Enter the admin token once; it is kept for this browser session and sent on every write. */
export default function TokenField() {
  const token = useAdminToken();
  const [draft, setDraft] = useState("");

  if (token) {
    return (
      <div className="token-field" data-testid="token-set">
        <span className="small">admin token set</span>
        <button type="button" className="link-button small" onClick={() => setAdminToken(null)}>
          forget
        </button>
      </div>
    );
  }

  const save = (e: FormEvent) => {
    e.preventDefault();
    setAdminToken(draft);
    setDraft("");
  };

  return (
    <form className="token-field" onSubmit={save}>
      <label className="small" htmlFor="admin-token">
        Admin token
      </label>
      <input
        id="admin-token"
        type="password"
        autoComplete="off"
        value={draft}
        placeholder="needed to launch and edit"
        onChange={(e) => setDraft(e.target.value)}
      />
      <button type="submit" disabled={!draft.trim()}>
        Save
      </button>
    </form>
  );
}
