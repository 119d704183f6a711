export default function LaunchPage() {
  return <section><h2>Launch</h2></section>;
}
