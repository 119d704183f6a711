// The API tokens (admin): who may write and since when; make one (its secret shown once) or
// revoke one (asked first), which the backend refuses from its next request on.
import { useCallback, useEffect, useState, type FormEvent } from "react";
import { createToken, errorMessage, fetchTokens, revokeToken } from "../api";
import { useAdminToken } from "../auth";
import ConfirmButton from "../components/ConfirmButton";
import ErrorBanner from "../components/ErrorBanner";
import { formatTime } from "../components/format";
import type { ApiToken, Role, TokenCreated } from "../types";

export default function TokensPage() {
  const admin = useAdminToken();
  const [tokens, setTokens] = useState<ApiToken[] | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [made, setMade] = useState<TokenCreated | null>(null);
  const [name, setName] = useState("");
  const [role, setRole] = useState<Role>("automation");

  const load = useCallback(() => {
    if (!admin) return;
    fetchTokens().then(setTokens, (err: unknown) => setError(`Could not list tokens — ${errorMessage(err)}`));
  }, [admin]);
  useEffect(load, [load]);

  if (!admin) return <p className="muted">Enter the admin token in the header to see, make and revoke tokens.</p>;

  const make = async (e: FormEvent) => {
    e.preventDefault();
    setError(null);
    try {
      setMade(await createToken(name.trim(), role));
      setName("");
      load();
    } catch (err) {
      setError(`Could not make the token — ${errorMessage(err)}`);
    }
  };
  const revoke = async (id: number) => {
    setError(null);
    try {
      await revokeToken(id);
      load();
    } catch (err) {
      setError(`Could not revoke token ${id} — ${errorMessage(err)}`);
    }
  };

  return (
    <section className="panel">
      <h2>API tokens</h2>
      <form className="toolbar" onSubmit={(e) => void make(e)}>
        <label>
          Name <input value={name} maxLength={128} onChange={(e) => setName(e.target.value)} placeholder="ci-nightly" />
        </label>
        <label>
          Role{" "}
          <select value={role} onChange={(e) => setRole(e.target.value as Role)}>
            <option value="automation">automation (launch, edit runs)</option>
            <option value="admin">admin (everything)</option>
          </select>
        </label>
        <button type="submit" disabled={!name.trim()}>
          Make token
        </button>
      </form>
      {made && (
        <p data-testid="token-secret">
          Token {made.id} ({made.name}), shown only now: <code>{made.token}</code>
        </p>
      )}
      <ErrorBanner message={error} />
      {tokens && (
        <table className="table" data-testid="tokens">
          <thead>
            <tr>
              <th>Id</th>
              <th>Name</th>
              <th>Role</th>
              <th>Made</th>
              <th>Revoked</th>
              <th />
            </tr>
          </thead>
          <tbody>
            {tokens.map((t) => (
              <tr key={t.id} data-token-id={t.id} className={t.revoked_at ? "archived" : undefined}>
                <td className="num">{t.id}</td>
                <td>{t.name}</td>
                <td>{t.role}</td>
                <td>{formatTime(t.created_at)}</td>
                <td>{t.revoked_at ? formatTime(t.revoked_at) : "—"}</td>
                <td className="row-actions">
                  {!t.revoked_at && (
                    <ConfirmButton
                      label="Revoke…"
                      question="Scripts using it stop at once."
                      confirm={`Revoke token ${t.id}`}
                      className="danger small"
                      onConfirm={() => void revoke(t.id)}
                    />
                  )}
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}
