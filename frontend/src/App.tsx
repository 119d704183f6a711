import { useState } from "react";
import Header from "./components/Header";
import Tabs, { type TabId } from "./components/Tabs";
import GoalsPage from "./components/GoalsPage";
import RunsPage from "./components/RunsPage";

const TABS: { id: TabId; label: string }[] = [
  { id: "goals", label: "Goals & prompts" },
  { id: "runs", label: "Runs" },
];

export default function App() {
  const [tab, setTab] = useState<TabId>("goals");

  return (
    <div className="app">
      <Header />
      <Tabs tabs={TABS} active={tab} onSelect={setTab} />
      <main className="page">{tab === "goals" ? <GoalsPage /> : <RunsPage />}</main>
    </div>
  );
}
