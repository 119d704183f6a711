export default function RunsPage() {
  return (
    <section>
      <h2>Runs</h2>
      <p className="muted">No runs yet — launching arrives with the scheduler.</p>
    </section>
  );
}
