// Placeholder: engineer B replaces this page (versions, editor, diff, try it).
import GoalsPage from "../components/GoalsPage";

export default function PromptsPage() {
  return <GoalsPage />;
}
