import Header from "./components/Header";
import Tabs, { type Tab } from "./components/Tabs";
import { href, useRoute, type PageId } from "./components/route";
import CaptionsPage from "./pages/Captions";
import ComparePage from "./pages/Compare";
import LaunchPage from "./pages/Launch";
import PromptsPage from "./pages/Prompts";
import RunDetailPage from "./pages/RunDetail";
import RunsPage from "./pages/Runs";
import TokensPage from "./pages/Tokens";

const TABS: Tab[] = [
  { id: "runs", label: "Runs", href: href("runs") },
  { id: "launch", label: "Launch", href: href("launch") },
  { id: "compare", label: "Compare", href: href("compare") },
  { id: "captions", label: "Captions", href: href("captions") },
  { id: "prompts", label: "Prompts", href: href("prompts") },
  { id: "tokens", label: "Tokens", href: href("tokens") },
];

export default function App() {
  const route = useRoute();
  // The run detail page belongs under the Runs tab.
  const active: PageId = route.page === "run" ? "runs" : route.page;

  let page;
  switch (route.page) {
    case "run":
      page = <RunDetailPage key={route.runId} runId={route.runId ?? 0} />;
      break;
    case "launch":
      page = <LaunchPage />;
      break;
    case "compare":
      page = <ComparePage params={route.params} />;
      break;
    case "captions":
      page = <CaptionsPage />;
      break;
    case "prompts":
      page = <PromptsPage />;
      break;
    case "tokens":
      page = <TokensPage />;
      break;
    default:
      page = <RunsPage />;
  }

  return (
    <div className="app">
      <Header />
      <Tabs tabs={TABS} active={active} />
      <main className="page">{page}</main>
    </div>
  );
}
