export default function RunsPage() {
  return <section><h2>Runs</h2></section>;
}
