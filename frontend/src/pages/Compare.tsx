export default function ComparePage(_props: { params: URLSearchParams }) {
  return <section><h2>Compare</h2></section>;
}
