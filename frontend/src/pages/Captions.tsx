// Placeholder: engineer B replaces this page (caption browser, label overrides).
export default function CaptionsPage() {
  return (
    <section>
      <h2>Captions</h2>
      <p className="muted">The caption browser is coming.</p>
    </section>
  );
}
